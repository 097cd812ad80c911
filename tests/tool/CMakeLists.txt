apb_add_test(tool_test SOURCES preset_test.cc LIBS apb_tool)
add_test(NAME tool_resume_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh $<TARGET_FILE:apb>)
add_test(NAME tool_reproduce_bookkeeping_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/reproduce_bookkeeping_test.py)
add_test(NAME tool_reproduce_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/reproduce_test.sh $<TARGET_FILE:apb>)
