// Whole vectors in and out of a checkpoint file: the pieces each component's Save and Load
// write their state with (dataset shape checked on read).
#pragma once

#include <span>
#include <string>
#include <vector>

#include "storage/hdf5.h"

namespace apb::rl {

// Writes `v` as dataset `name`, a vector unless `shape` is given.
template <class T>
void WriteVector(h5::File& f, const std::string& name, const std::vector<T>& v,
                 h5::Shape shape = {}) {
  if (shape.empty()) shape = {v.size()};
  f.Write<T>(name, std::span<const T>(v), shape);
}

// Reads dataset `name`, which must have exactly `shape`.
template <class T>
std::vector<T> ReadVector(const h5::File& f, const std::string& name, const h5::Shape& shape) {
  size_t count = 1;
  for (hsize_t d : shape) count *= d;
  std::vector<T> v(count);
  f.Read<T>(name, shape, std::span<T>(v));
  return v;
}

}  // namespace apb::rl
