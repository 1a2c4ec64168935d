# The engine, no gRPC. Sub-modules in dependency order.
add_subdirectory(util)
add_subdirectory(geo)
add_subdirectory(geometry)
add_subdirectory(image)
add_subdirectory(localization)
add_subdirectory(fusion)
