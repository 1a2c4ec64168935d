# Generates C++ for the wire protocol into the build tree (gRPC route_guide style).
set(proto_files
  ${CMAKE_CURRENT_SOURCE_DIR}/geoloc/v1/common.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/geoloc/v1/localization.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/geoloc/v1/map.proto)
set(gen_dir ${PROJECT_BINARY_DIR}/proto)
set(gen_srcs)
foreach(proto ${proto_files})
  get_filename_component(name ${proto} NAME_WE)
  set(out ${gen_dir}/geoloc/v1/${name})
  list(APPEND gen_srcs ${out}.pb.cc ${out}.grpc.pb.cc)
  add_custom_command(
    OUTPUT ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h
    COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_dir}
    COMMAND ${GEOLOC_PROTOC}
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${gen_dir} --grpc_out=${gen_dir}
      --plugin=protoc-gen-grpc=${GEOLOC_GRPC_CPP_PLUGIN}
      ${proto}
    DEPENDS ${proto_files}
    COMMENT "protoc ${name}.proto")
endforeach()
add_library(geoloc_proto STATIC ${gen_srcs})
add_library(geoloc::proto ALIAS geoloc_proto)
target_include_directories(geoloc_proto PUBLIC ${gen_dir})
target_link_libraries(geoloc_proto PUBLIC gRPC::grpc++ protobuf::libprotobuf)
