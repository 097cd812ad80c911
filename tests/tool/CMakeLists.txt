apb_add_test(tool_test SOURCES preset_test.cc LIBS apb_tool)
add_test(NAME tool_resume_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh $<TARGET_FILE:apb>)
# `apb --version` names the version, the CPU and the GEMM kernel (results depend on the last two)
add_test(NAME tool_version_test COMMAND apb --version)
set_tests_properties(tool_version_test PROPERTIES PASS_REGULAR_EXPRESSION
  "^apb [0-9.]+\ncpu: [^\n]+\ngemm: (avx512 8x32|avx2 6x16|eigen)\n")
