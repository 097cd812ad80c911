#include "storage/learner_blocks.h"

#include <charconv>
#include <cstring>
#include <optional>
#include <set>

#include "common/error.h"

namespace apb::storage {
namespace {

constexpr const char* kMark = "learners";

// Calls f(T{}) with the element type that File::ElementType names.
template <class F>
void ForType(const std::string& type, F&& f) {
  if (type == "float32") return f(float{});
  if (type == "float64") return f(double{});
  if (type == "int32") return f(int32_t{});
  if (type == "int64") return f(int64_t{});
  if (type == "uint8") return f(uint8_t{});
  if (type == "uint64") return f(uint64_t{});
  APB_CHECK(false);
}

// A dataset's values as bytes, with what it takes to write them again.
struct Values {
  std::string type;
  h5::Shape shape;
  std::vector<std::byte> bytes;
};

Values ReadValues(const h5::File& f, const std::string& name) {
  Values v;
  v.type = f.ElementType(name);
  ForType(v.type, [&](auto zero) {
    using T = decltype(zero);
    const std::vector<T> data = f.ReadAll<T>(name, &v.shape);
    v.bytes.resize(data.size() * sizeof(T));
    if (!data.empty()) std::memcpy(v.bytes.data(), data.data(), v.bytes.size());
  });
  return v;
}

void WriteValues(h5::File& f, const std::string& name, const Values& v) {
  ForType(v.type, [&](auto zero) {
    using T = decltype(zero);
    const std::span<const T> data(reinterpret_cast<const T*>(v.bytes.data()),
                                  v.bytes.size() / sizeof(T));
    f.Write<T>(name, data, v.shape);
  });
}

std::string MarkOf(const h5::File& f, const std::string& name) {
  return f.HasAttribute(name, kMark) ? f.ReadStringAttribute(name, kMark) : "";
}

// The file's datasets, and its groups marked "groups".
struct Layout {
  std::vector<std::string> datasets, learner_groups;
};

Layout ReadLayout(const h5::File& f) {
  Layout l;
  std::vector<std::string> groups;
  f.ListObjects(&l.datasets, &groups);
  for (const std::string& g : groups)
    if (MarkOf(f, g) == "groups") l.learner_groups.push_back(g);
  return l;
}

// A dataset below a learner group: GROUP/<learner>/REST.
struct InLearnerGroup {
  std::string group;
  int64_t learner = 0;
  std::string rest;
};

std::optional<InLearnerGroup> LearnerGroupOf(const h5::File& f, const std::string& name,
                                             const std::vector<std::string>& groups) {
  for (const std::string& g : groups) {
    if (name.rfind(g + "/", 0) != 0) continue;
    const size_t begin = g.size() + 1, slash = name.find('/', begin);
    if (slash == std::string::npos) f.Fail(name, "a dataset where a learner's group belongs");
    InLearnerGroup in{g, 0, name.substr(slash + 1)};
    const char* first = name.data() + begin;
    const char* last = name.data() + slash;
    const auto [end, ec] = std::from_chars(first, last, in.learner);
    if (ec != std::errc() || end != last || in.learner < 0)
      f.Fail(name, "below learner group '" + g + "', but not named by a learner index");
    return in;
  }
  return std::nullopt;
}

std::string LearnerPath(const InLearnerGroup& in, int64_t learner) {
  return in.group + "/" + std::to_string(learner) + "/" + in.rest;
}

// Rows per learner of a "rows" dataset of `learners` learners.
hsize_t RowsPerLearner(const h5::File& f, const std::string& name, const h5::Shape& shape,
                       int64_t learners) {
  if (shape.empty() || learners <= 0 || shape[0] % static_cast<hsize_t>(learners) != 0) {
    f.Fail(name, "marked as learner rows, but its shape " + h5::ShapeString(shape) +
                     " does not divide over " + std::to_string(learners) + " learners");
  }
  return shape[0] / static_cast<hsize_t>(learners);
}

}  // namespace

void MarkLearnerRows(h5::File& f, const std::string& dataset) {
  f.WriteAttribute(dataset, kMark, std::string("rows"));
}
void MarkLearnerGroups(h5::File& f, const std::string& group) {
  f.WriteAttribute(group, kMark, std::string("groups"));
}
void MarkRankZero(h5::File& f, const std::string& dataset) {
  f.WriteAttribute(dataset, kMark, std::string("rank0"));
}

bool HasLearnerMarks(const h5::File& f) {
  std::vector<std::string> datasets, groups;
  f.ListObjects(&datasets, &groups);
  for (const auto* names : {&datasets, &groups})
    for (const std::string& name : *names)
      if (f.HasAttribute(name, kMark)) return true;
  return false;
}

LearnerBlockMerger::LearnerBlockMerger(h5::File* out, int64_t total) : out_(out), total_(total) {
  APB_CHECK(out_ != nullptr && total_ > 0);
}

void LearnerBlockMerger::Add(const h5::File& part, int64_t first, int64_t count) {
  APB_CHECK(first == next_ && count > 0 && first + count <= total_);
  const bool leading = first == 0;
  const Layout layout = ReadLayout(part);
  std::set<std::string> shared_seen;
  for (const std::string& name : layout.datasets) {
    if (const auto in = LearnerGroupOf(part, name, layout.learner_groups)) {
      if (in->learner >= count)
        part.Fail(name, "learner " + std::to_string(in->learner) + " of a part of " +
                            std::to_string(count));
      WriteValues(*out_, LearnerPath(*in, first + in->learner), ReadValues(part, name));
      continue;
    }
    const std::string mark = MarkOf(part, name);
    if (mark == "rank0") {
      if (leading) {
        WriteValues(*out_, name, ReadValues(part, name));
        MarkRankZero(*out_, name);
      }
    } else if (mark == "rows") {
      Values v = ReadValues(part, name);
      const hsize_t per = RowsPerLearner(part, name, v.shape, count);
      auto it = rows_.find(name);
      if (leading) {
        rows_[name] = Rows{v.type, v.shape, std::move(v.bytes)};
        continue;
      }
      if (it == rows_.end()) part.Fail(name, "learner rows that the earlier ranks' parts lack");
      Rows& r = it->second;
      const h5::Shape tail(v.shape.begin() + 1, v.shape.end());
      if (v.type != r.type || tail != h5::Shape(r.shape.begin() + 1, r.shape.end()) ||
          per != r.shape[0] / static_cast<hsize_t>(first))
        part.Fail(name, "type or shape " + h5::ShapeString(v.shape) + " unlike the earlier parts'");
      r.shape[0] += v.shape[0];
      r.bytes.insert(r.bytes.end(), v.bytes.begin(), v.bytes.end());
    } else if (leading) {
      WriteValues(*out_, name, ReadValues(part, name));
      shared_.push_back(name);
    } else {
      const Values mine = ReadValues(part, name), first_part = ReadValues(*out_, name);
      if (mine.type != first_part.type || mine.shape != first_part.shape ||
          mine.bytes != first_part.bytes)
        part.Fail(name, "differs from the first part's: the ranks disagree on shared state");
      shared_seen.insert(name);
    }
  }
  if (!leading && shared_seen.size() != shared_.size())
    part.Fail("/", "lacks shared datasets that the first part has");
  for (const std::string& g : layout.learner_groups)
    if (out_->Exists(g) && !out_->HasAttribute(g, kMark)) MarkLearnerGroups(*out_, g);
  next_ += count;
}

void LearnerBlockMerger::Finish() {
  if (next_ != total_)
    throw Error("checkpoint: the parts hold " + std::to_string(next_) + " of " +
                std::to_string(total_) + " learners");
  for (const auto& [name, r] : rows_) {
    WriteValues(*out_, name, Values{r.type, r.shape, r.bytes});
    MarkLearnerRows(*out_, name);
  }
}

void ExtractLearnerBlock(const h5::File& whole, int64_t total, int64_t first, int64_t count,
                         h5::File* out) {
  APB_CHECK(out != nullptr && first >= 0 && count > 0 && first + count <= total);
  const Layout layout = ReadLayout(whole);
  for (const std::string& name : layout.datasets) {
    if (const auto in = LearnerGroupOf(whole, name, layout.learner_groups)) {
      if (in->learner >= total)
        whole.Fail(name, "learner " + std::to_string(in->learner) + " of " +
                             std::to_string(total));
      if (in->learner >= first && in->learner < first + count)
        WriteValues(*out, LearnerPath(*in, in->learner - first), ReadValues(whole, name));
      continue;
    }
    const std::string mark = MarkOf(whole, name);
    Values v = ReadValues(whole, name);
    if (mark == "rows") {
      const hsize_t per = RowsPerLearner(whole, name, v.shape, total);
      const size_t row_bytes = v.shape[0] == 0 ? 0 : v.bytes.size() / v.shape[0];
      const size_t begin = first * per * row_bytes, end = (first + count) * per * row_bytes;
      v.bytes = std::vector<std::byte>(v.bytes.begin() + begin, v.bytes.begin() + end);
      v.shape[0] = count * per;
    }
    WriteValues(*out, name, v);
    if (mark == "rows") MarkLearnerRows(*out, name);
    if (mark == "rank0") MarkRankZero(*out, name);
  }
  for (const std::string& g : layout.learner_groups)
    if (out->Exists(g)) MarkLearnerGroups(*out, g);
}

}  // namespace apb::storage
