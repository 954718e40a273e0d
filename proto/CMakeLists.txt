# proto/: every Protobuf schema of the project (*.proto here), one library.
set(TELEMENTOR_PROTO_FILES ${CMAKE_CURRENT_SOURCE_DIR}/haptic.proto ${CMAKE_CURRENT_SOURCE_DIR}/ve.proto)
set(TELEMENTOR_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${TELEMENTOR_PROTO_OUT}/telementor/proto)

add_library(telementor_proto ${TELEMENTOR_PROTO_FILES})
add_library(telementor::proto ALIAS telementor_proto)
# Generated code lands in gen/telementor/proto/*.pb.h so it is included as
# "telementor/proto/<name>.pb.h", matching the other components' layout.
protobuf_generate(TARGET telementor_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${TELEMENTOR_PROTO_OUT}/telementor/proto
  APPEND_PATH)
target_include_directories(telementor_proto PUBLIC
  $<BUILD_INTERFACE:${TELEMENTOR_PROTO_OUT}>
  $<BUILD_INTERFACE:${TELEMENTOR_PROTO_OUT}/telementor/proto>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_proto PUBLIC protobuf::libprotobuf)
set_target_properties(telementor_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Generated code is not held to the project's warning flags; sanitizers still apply.
telementor_add_sanitizers(telementor_proto)
