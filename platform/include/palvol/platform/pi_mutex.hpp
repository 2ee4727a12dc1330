// A mutex with priority inheritance (PTHREAD_PRIO_INHERIT): when a real-time thread waits for a
// lock that a normal thread holds, the holder runs at the waiter's priority until it lets go, so
// the real-time thread never waits for a third thread of priority in between. BasicLockable, for
// std::lock_guard.
#pragma once

#include <pthread.h>

namespace palvol {

class PiMutex {
 public:
  PiMutex() {
    pthread_mutexattr_t a;
    pthread_mutexattr_init(&a);
    pthread_mutexattr_setprotocol(&a, PTHREAD_PRIO_INHERIT);
    pthread_mutex_init(&m_, &a);
    pthread_mutexattr_destroy(&a);
  }
  ~PiMutex() { pthread_mutex_destroy(&m_); }
  PiMutex(const PiMutex&) = delete;
  PiMutex& operator=(const PiMutex&) = delete;

  void lock() { pthread_mutex_lock(&m_); }
  void unlock() { pthread_mutex_unlock(&m_); }

 private:
  pthread_mutex_t m_;
};

}  // namespace palvol
