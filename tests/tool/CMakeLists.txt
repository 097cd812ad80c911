apb_add_test(tool_test SOURCES preset_test.cc cmd_coverage_test.cc LIBS apb_tool)
foreach(cmd td3 sac)
  add_test(NAME tool_resume_${cmd}_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh $<TARGET_FILE:apb> ${cmd})
endforeach()
add_test(NAME tool_resume_varibad_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/varibad_resume_test.sh $<TARGET_FILE:apb>)
add_test(NAME tool_files_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/files_test.sh $<TARGET_FILE:apb>)
add_test(NAME tool_reproduce_bookkeeping_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/reproduce_bookkeeping_test.py)
add_test(NAME tool_reproduce_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/reproduce_test.sh $<TARGET_FILE:apb>)
# `apb --version` names the version, the CPU and the GEMM kernel (results depend on the last two)
add_test(NAME tool_version_test COMMAND apb --version)
set_tests_properties(tool_version_test PROPERTIES PASS_REGULAR_EXPRESSION
  "^apb [0-9.]+\ncpu: [^\n]+\ngemm: (avx512 8x32|avx2 6x16|eigen)\n")
apb_add_test(tool_pearl_preset_test SOURCES pearl_preset_test.cc LIBS apb_tool)
add_test(NAME tool_pearl_resume_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pearl_resume_test.sh $<TARGET_FILE:apb>)
add_test(NAME tool_pearl_test_only_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pearl_test_only_test.sh $<TARGET_FILE:apb>)
apb_add_test(tool_maml_preset_test SOURCES maml_preset_test.cc LIBS apb_tool)
foreach(variant maml cavia)
  add_test(NAME tool_maml_resume_${variant}_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/maml_resume_test.sh $<TARGET_FILE:apb> ${variant})
  add_test(NAME tool_maml_test_only_${variant}_test
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/maml_test_only_test.sh $<TARGET_FILE:apb> ${variant})
endforeach()
add_test(NAME tool_meta_dt_resume_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/meta_dt_resume_test.sh $<TARGET_FILE:apb>)
add_test(NAME tool_meta_dt_collect_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/meta_dt_collect_test.sh $<TARGET_FILE:apb>)
apb_add_test(tool_meta_dt_preset_test SOURCES meta_dt_preset_test.cc LIBS apb_tool)
