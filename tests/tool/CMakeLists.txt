apb_add_test(tool_test SOURCES preset_test.cc cmd_coverage_test.cc LIBS apb_tool)
add_test(NAME tool_resume_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh $<TARGET_FILE:apb>)
add_test(NAME tool_files_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/files_test.sh $<TARGET_FILE:apb>)
