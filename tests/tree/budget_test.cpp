#include "treekit/tree/budget.h"

#include <cstring>
#include <memory>

#include <gtest/gtest.h>

#include "treekit/tree/errors.h"

namespace treekit {
namespace {

constexpr std::size_t kMiB = 1024 * 1024;

// The peak rises by what is touched past it, and never falls.
TEST(Budget, PeakResidentMemoryFollowsWhatIsTouched) {
  const std::uint64_t before = peak_resident_bytes();
  ASSERT_GT(before, 0u);
  const std::size_t size = std::size_t(before) + 64 * kMiB;  // past any earlier peak
  {
    const std::unique_ptr<char[]> block = std::make_unique_for_overwrite<char[]>(size);
    std::memset(block.get(), 1, size);
    volatile char sink = block[size - 1];
    (void)sink;
  }
  const std::uint64_t after = peak_resident_bytes();
  EXPECT_GE(after, before + 60 * kMiB);
  EXPECT_GE(peak_resident_bytes(), after) << "a peak does not fall when the memory is freed";
}

TEST(Budget, BytesAreFormattedInTheUnitThatFits) {
  EXPECT_EQ(format_bytes(300.0), "300 bytes");
  EXPECT_EQ(format_bytes(512.0 * kMiB), "512 MiB");
  EXPECT_EQ(format_bytes(1.5 * 1024 * kMiB), "1.5 GiB");
}

TEST(Budget, AnEstimateOverTheBudgetIsRefusedWithTheFigure) {
  const double over = 2.0 * double(memory_budget().bytes);
  try {
    check_memory_budget(over, "render");
    FAIL() << "not refused";
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find("render: needs about"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(check_memory_budget(1024.0, "render"));
}

}  // namespace
}  // namespace treekit
