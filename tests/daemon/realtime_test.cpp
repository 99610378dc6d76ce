// The daemon's threads and the loop's CPU ([loop] cpu): keep_off_rt_cpu moves the calling thread
// off the loop's CPU, and the threads it starts inherit that. Runs in a thread of its own so
// that the test process keeps its affinity.
#include "boomdamp/loop/realtime.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>

#include <thread>

namespace boomdamp::loop {
namespace {

cpu_set_t affinity() {
  cpu_set_t set;
  CPU_ZERO(&set);
  EXPECT_EQ(pthread_getaffinity_np(pthread_self(), sizeof(set), &set), 0);
  return set;
}

TEST(KeepOffRtCpu, TheOtherThreadsLeaveTheLoopsCpuAndTheirChildrenInheritIt) {
  const cpu_set_t all = affinity();
  if (CPU_COUNT(&all) < 2) GTEST_SKIP() << "one CPU: nothing to keep apart";
  int last = -1;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &all)) last = c;
  }
  std::thread([&] {
    daemon::LoopConfig cfg;
    cfg.cpu = last;
    EXPECT_EQ(keep_off_rt_cpu(cfg), "");
    const cpu_set_t mine = affinity();
    EXPECT_FALSE(CPU_ISSET(last, &mine));
    EXPECT_EQ(CPU_COUNT(&mine), CPU_COUNT(&all) - 1);
    std::thread([&] {
      const cpu_set_t child = affinity();
      EXPECT_FALSE(CPU_ISSET(last, &child));
    }).join();
  }).join();
}

TEST(KeepOffRtCpu, NothingWithoutAPinnedLoopOrWithACpuTheMachineLacks) {
  const cpu_set_t all = affinity();
  std::thread([&] {
    daemon::LoopConfig cfg;
    cfg.cpu = -1;
    EXPECT_EQ(keep_off_rt_cpu(cfg), "");
    cfg.cpu = 1023;  // not in this machine's set: the RT thread's pinning warns, this leaves it
    EXPECT_EQ(keep_off_rt_cpu(cfg), "");
    const cpu_set_t mine = affinity();
    EXPECT_TRUE(CPU_EQUAL(&mine, &all));
  }).join();
}

}  // namespace
}  // namespace boomdamp::loop
