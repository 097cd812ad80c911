// One contiguous parameter slab per network, with a gradient slab of the same layout.
// Tensors are registered by name and shape into groups, then Allocate() lays them out group by
// group (each group one contiguous, 64-byte-aligned range), so Adam runs one flat loop per group,
// the Polyak target update is one axpby and a target copy one memcpy.
// A frozen group gets no weight-gradient work in any layer and no optimiser step.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace apb::nn {

struct TensorInfo {
  std::string name;
  std::vector<int64_t> shape;
  int group = 0;
  int64_t offset = 0;  // into the slab, in floats; set by Allocate()
  int64_t size = 0;    // product of shape
};

struct GroupInfo {
  std::string name;
  bool frozen = false;
  int64_t begin = 0;  // slab range [begin, end) after Allocate(), padding included
  int64_t end = 0;
};

class ParamSet {
 public:
  ParamSet() = default;
  ParamSet(const ParamSet&) = delete;             // layers point at their ParamSet
  ParamSet& operator=(const ParamSet&) = delete;

  // Registration, before Allocate(). Names must be unique; throws apb::Error otherwise.
  int AddGroup(const std::string& name);
  int AddTensor(const std::string& name, std::vector<int64_t> shape, int group);
  // Lays out and zero-fills values and gradients. Called once.
  void Allocate();
  bool allocated() const { return values_ != nullptr; }

  float* Value(int tensor);  // (shape...) of tensor `tensor`
  const float* Value(int tensor) const;
  float* Grad(int tensor);
  const float* Grad(int tensor) const;

  std::span<float> values() { return {values_.get(), static_cast<size_t>(size_)}; }
  std::span<const float> values() const { return {values_.get(), static_cast<size_t>(size_)}; }
  std::span<float> grads() { return {grads_.get(), static_cast<size_t>(size_)}; }
  std::span<const float> grads() const { return {grads_.get(), static_cast<size_t>(size_)}; }
  // The slab range of one group, padding included (the span an optimiser of that group sees).
  std::span<float> values(int group) { return values().subspan(Begin(group), Length(group)); }
  std::span<const float> values(int group) const {
    return values().subspan(Begin(group), Length(group));
  }
  std::span<float> grads(int group) { return grads().subspan(Begin(group), Length(group)); }
  std::span<const float> grads(int group) const {
    return grads().subspan(Begin(group), Length(group));
  }

  // Gradients accumulate in every Backward; zero them explicitly before each step.
  void ZeroGrad();
  void ZeroGrad(int group);

  void SetFrozen(int group, bool frozen);
  bool frozen(int group) const { return groups_.at(group).frozen; }

  const std::vector<TensorInfo>& tensors() const { return tensors_; }
  const std::vector<GroupInfo>& groups() const { return groups_; }
  int64_t size() const { return size_; }  // slab length in floats, padding included
  // Index of the tensor or group with this name, or -1.
  int FindTensor(const std::string& name) const;
  int FindGroup(const std::string& name) const;

 private:
  size_t Begin(int group) const { return static_cast<size_t>(groups_.at(group).begin); }
  size_t Length(int group) const {
    return static_cast<size_t>(groups_.at(group).end - groups_.at(group).begin);
  }
  struct FreeDeleter {
    void operator()(float* p) const;
  };
  std::vector<TensorInfo> tensors_;
  std::vector<GroupInfo> groups_;
  int64_t size_ = 0;
  std::unique_ptr<float[], FreeDeleter> values_;  // (size_)
  std::unique_ptr<float[], FreeDeleter> grads_;   // (size_)
};

// Whether two sets have the same tensors (names, shapes, layout); targets must.
bool SameLayout(const ParamSet& a, const ParamSet& b);

// dst = src, all values (gradients untouched). Throws apb::Error unless SameLayout.
void CopyParams(const ParamSet& src, ParamSet& dst);

// Polyak target update dst = (1 - tau) * dst + tau * src over the whole slab.
void PolyakUpdate(const ParamSet& src, float tau, ParamSet& dst);

}  // namespace apb::nn
