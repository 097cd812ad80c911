#include "storage/state_sample.h"

#include "common/error.h"
#include "storage/finite.h"
#include "storage/hdf5.h"
#include "storage/hdf5_atomic.h"

namespace apb::storage {

void WriteStateSample(const std::string& path, const StateSample& s) {
  if (s.num_tasks < 1 || s.per_task < 1 || s.obs_dim < 1 ||
      s.states.size() != static_cast<size_t>(s.num_tasks * s.per_task * s.obs_dim))
    throw Error("state sample " + path + ": states do not match (tasks x states x obs_dim)");
  if (const int64_t i = FirstNonFinite(s.states); i >= 0)
    throw Error("state sample " + path + ": state " + std::to_string(i / s.obs_dim) +
                " holds a non-finite value");
  h5::CreateAtomically(path, [&](h5::File& f) {
    f.Write<float>("states", s.states,
                   {static_cast<hsize_t>(s.num_tasks), static_cast<hsize_t>(s.per_task),
                    static_cast<hsize_t>(s.obs_dim)});
  });
}

StateSample ReadStateSample(const std::string& path) {
  const h5::File f = h5::File::OpenReadOnly(path);
  h5::Shape shape;
  StateSample s;
  s.states = f.ReadAll<float>("states", &shape);
  if (shape.size() != 3 || shape[0] == 0 || shape[1] == 0 || shape[2] == 0)
    f.Fail("states", "expected (tasks x states x obs_dim), found " + h5::ShapeString(shape));
  s.num_tasks = static_cast<int64_t>(shape[0]);
  s.per_task = static_cast<int64_t>(shape[1]);
  s.obs_dim = static_cast<int64_t>(shape[2]);
  if (const int64_t i = FirstNonFinite(s.states); i >= 0)
    f.Fail("states", "task " + std::to_string(i / s.obs_dim / s.per_task) + ", state " +
                         std::to_string(i / s.obs_dim % s.per_task) + " holds " +
                         std::to_string(s.states[i]) + " (not finite)");
  return s;
}

}  // namespace apb::storage
