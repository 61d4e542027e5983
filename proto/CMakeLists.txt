# brrdf::proto — the brrdf.v1 gRPC API: generated C++ only (docs/architecture.md §3: only daemon/ and client/
# include the *.pb.h; they convert at the edge).
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

set(brrdf_protos types rig plan session data)
set(generated)
foreach(name ${brrdf_protos})
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/brrdf/v1/${name}.proto)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/brrdf/v1/${name})
  add_custom_command(
    OUTPUT ${out}.pb.cc ${out}.pb.h ${out}.grpc.pb.cc ${out}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${CMAKE_CURRENT_BINARY_DIR}
      --grpc_out=${CMAKE_CURRENT_BINARY_DIR}
      --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
      ${src}
    DEPENDS ${src} ${CMAKE_CURRENT_SOURCE_DIR}/brrdf/v1/types.proto
    COMMENT "protoc brrdf/v1/${name}.proto")
  list(APPEND generated ${out}.pb.cc ${out}.grpc.pb.cc)
endforeach()

add_library(brrdf_proto STATIC ${generated})
add_library(brrdf::proto ALIAS brrdf_proto)
# Generated code is not held to the project's warnings.
target_include_directories(brrdf_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(brrdf_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

# The Python stubs (Debian's grpc_python_plugin) for scripts and tests: build/proto/python.
find_program(BRRDF_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
set(python_out ${CMAKE_CURRENT_BINARY_DIR}/python)
set(python_generated)
foreach(name ${brrdf_protos})
  list(APPEND python_generated ${python_out}/brrdf/v1/${name}_pb2.py ${python_out}/brrdf/v1/${name}_pb2_grpc.py)
endforeach()
set(proto_sources)
foreach(name ${brrdf_protos})
  list(APPEND proto_sources ${CMAKE_CURRENT_SOURCE_DIR}/brrdf/v1/${name}.proto)
endforeach()
add_custom_command(
  OUTPUT ${python_generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${python_out}/brrdf/v1
  COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --python_out=${python_out}
          --grpc_out=${python_out} --plugin=protoc-gen-grpc=${BRRDF_GRPC_PYTHON_PLUGIN} ${proto_sources}
  COMMAND ${CMAKE_COMMAND} -E touch ${python_out}/brrdf/__init__.py ${python_out}/brrdf/v1/__init__.py
  DEPENDS ${proto_sources}
  COMMENT "grpc_python_plugin brrdf/v1/*.proto")
add_custom_target(brrdf_python_stubs ALL DEPENDS ${python_generated})
