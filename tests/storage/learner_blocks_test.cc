#include "storage/learner_blocks.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "storage/storage_test_util.h"

namespace apb::storage {
namespace {

// A file of 5 learners as one process writes it: learner rows of one and of two rows per
// learner, a learner group with a dataset of learner k's own length, shared and rank-0 values.
constexpr int64_t kLearners = 5;

void WriteWhole(h5::File& f) {
  std::vector<int64_t> rng;
  for (int64_t k = 0; k < kLearners; ++k) rng.insert(rng.end(), {10 * k, 10 * k + 1});
  f.Write<int64_t>("loop/rng", rng, {kLearners, 2});
  MarkLearnerRows(f, "loop/rng");
  std::vector<float> envs;
  for (int i = 0; i < 2 * kLearners * 3; ++i) envs.push_back(0.5f * static_cast<float>(i));
  f.Write<float>("sim/obs", envs, {2 * kLearners, 3});
  MarkLearnerRows(f, "sim/obs");
  for (int64_t k = 0; k < kLearners; ++k) {
    const std::vector<uint8_t> x(static_cast<size_t>(k), static_cast<uint8_t>(k));
    f.Write<uint8_t>("replay/" + std::to_string(k) + "/x", x, {static_cast<hsize_t>(k)});
  }
  MarkLearnerGroups(f, "replay");
  f.Write<double>("net/backbone", std::vector<double>{1.5, -2.5}, {2});
  f.Write<double>("loop/loss", std::vector<double>{0.25}, {1});
  MarkRankZero(f, "loop/loss");
}

h5::File Part(const h5::File& whole, int64_t first, int64_t count) {
  h5::File part = h5::File::CreateInMemory("part " + std::to_string(first));
  ExtractLearnerBlock(whole, kLearners, first, count, &part);
  return h5::File::OpenImage(part.Image(), "part " + std::to_string(first));
}

void ExpectSameDatasets(const h5::File& a, const h5::File& b) {
  std::vector<std::string> da, db, ga, gb;
  a.ListObjects(&da, &ga);
  b.ListObjects(&db, &gb);
  ASSERT_EQ(da, db);
  for (const std::string& name : da) {
    ASSERT_EQ(a.ElementType(name), b.ElementType(name)) << name;
    ASSERT_EQ(a.DatasetShape(name), b.DatasetShape(name)) << name;
    if (a.ElementType(name) == "float32") {
      h5::Shape s;
      EXPECT_EQ(a.ReadAll<float>(name, &s), b.ReadAll<float>(name, &s)) << name;
    }
    ASSERT_EQ(a.HasAttribute(name, "learners"), b.HasAttribute(name, "learners")) << name;
    if (a.HasAttribute(name, "learners")) {
      EXPECT_EQ(a.ReadStringAttribute(name, "learners"), b.ReadStringAttribute(name, "learners"));
    }
  }
}

TEST(InMemoryFile, ImageReadsBackAsTheFile) {
  // names as the checkpoint's parts have them, the same twice at once
  h5::File f = h5::File::CreateInMemory("/no/such/dir/checkpoint.h5 (rank 1's part)");
  h5::File g = h5::File::CreateInMemory("/no/such/dir/checkpoint.h5 (rank 1's part)");
  f.Write<float>("a/b", std::vector<float>{1, 2, 3}, {3});
  const h5::File back = h5::File::OpenImage(f.Image(), "/no/such/dir/checkpoint.h5 (rank 2's part)");
  h5::Shape shape;
  EXPECT_EQ(back.ReadAll<float>("a/b", &shape), (std::vector<float>{1, 2, 3}));
  EXPECT_TRUE(back.checksummed());
  const std::vector<std::byte> garbage(100, std::byte{7});
  EXPECT_NE(ErrorOf([&] { h5::File::OpenImage(garbage, "rank 2's part"); }).find("rank 2's part"),
            std::string::npos);
}

TEST(LearnerBlocks, ExtractCutsTheBlockOutAsOneProcessWouldWriteIt) {
  h5::File whole = h5::File::CreateInMemory("whole");
  WriteWhole(whole);
  const h5::File part = Part(whole, 1, 3);  // learners 1, 2, 3
  h5::Shape s;
  EXPECT_EQ(part.ReadAll<int64_t>("loop/rng", &s), (std::vector<int64_t>{10, 11, 20, 21, 30, 31}));
  EXPECT_EQ(s, (h5::Shape{3, 2}));
  const std::vector<float> obs = part.ReadAll<float>("sim/obs", &s);
  EXPECT_EQ(s, (h5::Shape{6, 3}));
  EXPECT_EQ(obs.front(), 0.5f * 6);  // learner 1's first env is row 2 of the whole
  EXPECT_EQ(part.ReadAll<uint8_t>("replay/0/x", &s), std::vector<uint8_t>(1, 1));
  EXPECT_EQ(part.ReadAll<uint8_t>("replay/2/x", &s), std::vector<uint8_t>(3, 3));
  EXPECT_FALSE(part.Exists("replay/3"));
  EXPECT_EQ(part.ReadAll<double>("net/backbone", &s), (std::vector<double>{1.5, -2.5}));
  EXPECT_EQ(part.ReadStringAttribute("replay", "learners"), "groups");
}

TEST(LearnerBlocks, MergedPartsAreTheWholeForAnyRankCount) {
  h5::File whole = h5::File::CreateInMemory("whole");
  WriteWhole(whole);
  for (const std::vector<int64_t>& bounds :
       {std::vector<int64_t>{0, 5}, {0, 3, 5}, {0, 2, 4, 5}, {0, 1, 2, 3, 4, 5}}) {
    h5::File merged = h5::File::CreateInMemory("merged");
    LearnerBlockMerger merger(&merged, kLearners);
    for (size_t r = 0; r + 1 < bounds.size(); ++r)
      merger.Add(Part(whole, bounds[r], bounds[r + 1] - bounds[r]), bounds[r],
                 bounds[r + 1] - bounds[r]);
    merger.Finish();
    SCOPED_TRACE(bounds.size() - 1);
    ExpectSameDatasets(whole, merged);
    h5::Shape s;
    EXPECT_EQ(merged.ReadAll<int64_t>("loop/rng", &s), whole.ReadAll<int64_t>("loop/rng", &s));
    EXPECT_EQ(merged.ReadAll<uint8_t>("replay/4/x", &s), std::vector<uint8_t>(4, 4));
  }
}

TEST(LearnerBlocks, MergeRefusesPartsThatDisagreeOnSharedState) {
  h5::File whole = h5::File::CreateInMemory("whole");
  WriteWhole(whole);
  h5::File other = h5::File::CreateInMemory("rank 1's part");
  ExtractLearnerBlock(whole, kLearners, 3, 2, &other);
  h5::File changed = h5::File::CreateInMemory("rank 1's changed part");
  // the same part, but with another backbone
  for (const std::string name : {"loop/rng", "sim/obs"}) {
    h5::Shape s;
    if (name == "loop/rng") {
      changed.Write<int64_t>(name, other.ReadAll<int64_t>(name, &s), s);
    } else {
      changed.Write<float>(name, other.ReadAll<float>(name, &s), s);
    }
    MarkLearnerRows(changed, name);
  }
  changed.Write<double>("net/backbone", std::vector<double>{1.5, -2.25}, {2});
  h5::File merged = h5::File::CreateInMemory("merged");
  LearnerBlockMerger merger(&merged, kLearners);
  merger.Add(Part(whole, 0, 3), 0, 3);
  const std::string error = ErrorOf([&] { merger.Add(changed, 3, 2); });
  EXPECT_NE(error.find("rank 1's changed part"), std::string::npos) << error;
  EXPECT_NE(error.find("net/backbone"), std::string::npos) << error;
  EXPECT_NE(error.find("disagree"), std::string::npos) << error;
}

TEST(LearnerBlocks, MergeRefusesMissingLearners) {
  h5::File whole = h5::File::CreateInMemory("whole");
  WriteWhole(whole);
  h5::File merged = h5::File::CreateInMemory("merged");
  LearnerBlockMerger merger(&merged, kLearners);
  merger.Add(Part(whole, 0, 3), 0, 3);
  EXPECT_NE(ErrorOf([&] { merger.Finish(); }).find("3 of 5 learners"), std::string::npos);
}

TEST(LearnerBlocks, ExtractRefusesRowsThatDoNotDivideOverTheLearners) {
  h5::File whole = h5::File::CreateInMemory("whole.h5");
  WriteWhole(whole);
  whole.Write<float>("odd", std::vector<float>(7, 1.0f), {7});
  MarkLearnerRows(whole, "odd");
  h5::File part = h5::File::CreateInMemory("part");
  const std::string error = ErrorOf([&] { ExtractLearnerBlock(whole, kLearners, 0, 2, &part); });
  EXPECT_NE(error.find("whole.h5"), std::string::npos) << error;
  EXPECT_NE(error.find("'odd'"), std::string::npos) << error;
  EXPECT_NE(error.find("does not divide over 5 learners"), std::string::npos) << error;
}

}  // namespace
}  // namespace apb::storage
