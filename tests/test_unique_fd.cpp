// UniqueFd: the descriptor is closed exactly once, by whichever owner holds it last; moved-from,
// released and reset owners close nothing. Checked on the raw numbers with fcntl(F_GETFD).
#include "palvol/platform/unique_fd.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <type_traits>
#include <utility>

using palvol::UniqueFd;

namespace {

int open_null() { return ::open("/dev/null", O_RDONLY | O_CLOEXEC); }

bool is_open(int fd) { return ::fcntl(fd, F_GETFD) != -1; }
bool is_closed(int fd) { return ::fcntl(fd, F_GETFD) == -1 && errno == EBADF; }

static_assert(!std::is_copy_constructible_v<UniqueFd> && !std::is_copy_assignable_v<UniqueFd>);
static_assert(std::is_nothrow_move_constructible_v<UniqueFd> && std::is_nothrow_move_assignable_v<UniqueFd>);
static_assert(sizeof(UniqueFd) == sizeof(int));

TEST(UniqueFd, EmptyByDefault) {
  const UniqueFd f;
  EXPECT_EQ(f.get(), -1);
  EXPECT_FALSE(f.valid());
  EXPECT_FALSE(f);
  const UniqueFd negative(-1);
  EXPECT_FALSE(negative);
}

TEST(UniqueFd, ClosesWhenDestroyed) {
  int raw = -1;
  {
    const UniqueFd f(open_null());
    raw = f.get();
    ASSERT_GE(raw, 0);
    EXPECT_TRUE(f.valid());
    EXPECT_TRUE(f);
    EXPECT_TRUE(is_open(raw));
  }
  EXPECT_TRUE(is_closed(raw));
}

TEST(UniqueFd, MovesCloseExactlyOnce) {
  int raw = -1, reused = -1;
  {
    UniqueFd a(open_null());
    raw = a.get();
    UniqueFd b(std::move(a));
    EXPECT_FALSE(a);  // NOLINT(bugprone-use-after-move): a moved-from owner is empty
    EXPECT_EQ(b.get(), raw);
    UniqueFd c;
    c = std::move(b);
    EXPECT_FALSE(b);  // NOLINT(bugprone-use-after-move)
    EXPECT_EQ(c.get(), raw);
    EXPECT_TRUE(is_open(raw));
    c.reset();
    EXPECT_TRUE(is_closed(raw));
    // The kernel hands out the lowest free number: most likely `raw` again. None of a, b, c may
    // close it when they go out of scope.
    reused = open_null();
    ASSERT_GE(reused, 0);
  }
  EXPECT_TRUE(is_open(reused));
  ::close(reused);
}

TEST(UniqueFd, MoveAssignmentClosesTheOneItHeld) {
  UniqueFd a(open_null());
  UniqueFd b(open_null());
  const int ra = a.get(), rb = b.get();
  b = std::move(a);
  EXPECT_TRUE(is_closed(rb));
  EXPECT_TRUE(is_open(ra));
  EXPECT_EQ(b.get(), ra);
  UniqueFd& alias = b;
  b = std::move(alias);  // self-move keeps it
  EXPECT_EQ(b.get(), ra);
  EXPECT_TRUE(is_open(ra));
}

TEST(UniqueFd, ReleaseGivesItUp) {
  int raw = -1;
  {
    UniqueFd f(open_null());
    raw = f.release();
    EXPECT_FALSE(f);
  }
  EXPECT_TRUE(is_open(raw));
  ::close(raw);
}

TEST(UniqueFd, ResetClosesTheOldOneAndTakesTheNew) {
  UniqueFd f(open_null());
  const int first = f.get();
  const int second = open_null();
  f.reset(second);
  EXPECT_TRUE(is_closed(first));
  EXPECT_EQ(f.get(), second);
  f.reset(second);  // the same number again: kept, not closed
  EXPECT_TRUE(is_open(second));
  f.reset();
  EXPECT_TRUE(is_closed(second));
  EXPECT_FALSE(f);
}

}  // namespace
