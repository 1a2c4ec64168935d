# An outside project using the installed thin client: configured by install_test.sh with
# CMAKE_PREFIX_PATH set to the install prefix only.
cmake_minimum_required(VERSION 3.25)
project(geoloc_client_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(geoloc_client 0.1 REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE geoloc::client)
