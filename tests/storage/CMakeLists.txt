apb_add_test(storage_hdf5_test SOURCES hdf5_test.cc LIBS apb_storage)
apb_add_test(storage_curve_file_test SOURCES curve_file_test.cc LIBS apb_storage)
apb_add_test(storage_dataset_test SOURCES dataset_test.cc LIBS apb_storage)
apb_add_test(storage_minari_test SOURCES minari_test.cc LIBS apb_storage)
apb_add_test(storage_state_sample_test SOURCES state_sample_test.cc LIBS apb_storage)
apb_add_test(storage_param_checkpoint_test SOURCES param_checkpoint_test.cc LIBS apb_storage)
apb_add_test(storage_dataset_reader_test SOURCES dataset_reader_test.cc LIBS apb_storage)
# every file kind apb reads, the policy file of src/rl included
apb_add_test(storage_fuzz_test SOURCES fuzz_test.cc LIBS apb_rl)
