add_library(apb_storage STATIC
  hdf5.cc
  hdf5_attribute.cc
  hdf5_append.cc
  hdf5_integrity.cc
  crc32c.cc
  curve_file.cc
  state_sample.cc
  dataset_writer.cc
  dataset_reader.cc
  minari.cc
  param_checkpoint.cc
  learner_blocks.cc
)
target_link_libraries(apb_storage PUBLIC apb_common apb_nn hdf5::hdf5)
