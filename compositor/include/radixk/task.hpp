// radixk::Task: the coroutine type of the round engine (compositor.hpp).
//
// The compositor's frame is written once, as coroutines, against a transport
// (transport.hpp). A transport that blocks (MPI, SMPI) returns awaitables that
// are ready at once, so a frame runs straight through like ordinary calls; the
// model engine's transport suspends a rank at each wait and resumes it when
// its simulated messages arrive, so p ranks' frames interleave in one thread.
//
//   Task<double> f();                 // lazily started
//   double x = co_await f();          // from another Task: runs f, resumes here
//   Task<void> t = g(); t.start();    // top level: runs until g first suspends
//   if (t.done()) t.result();         // rethrows what g threw
//
// Completion hands control back to the awaiting coroutine by symmetric
// transfer (no stack growth over many rounds).
#pragma once

#include <coroutine>
#include <exception>
#include <optional>
#include <utility>

namespace radixk {

template <class T = void>
class Task;

namespace detail {

struct TaskPromiseBase {
  std::coroutine_handle<> continuation = std::noop_coroutine();
  std::exception_ptr error;
  std::suspend_always initial_suspend() noexcept { return {}; }
  struct FinalAwaiter {
    bool await_ready() noexcept { return false; }
    template <class P>
    std::coroutine_handle<> await_suspend(std::coroutine_handle<P> h) noexcept {
      return h.promise().continuation;
    }
    void await_resume() noexcept {}
  };
  FinalAwaiter final_suspend() noexcept { return {}; }
  void unhandled_exception() noexcept { error = std::current_exception(); }
};

template <class T>
struct TaskPromise : TaskPromiseBase {
  std::optional<T> value;
  Task<T> get_return_object() noexcept;
  template <class U>
  void return_value(U&& v) {
    value.emplace(std::forward<U>(v));
  }
  T take() {
    if (error) std::rethrow_exception(error);
    return std::move(*value);
  }
};

template <>
struct TaskPromise<void> : TaskPromiseBase {
  Task<void> get_return_object() noexcept;
  void return_void() noexcept {}
  void take() {
    if (error) std::rethrow_exception(error);
  }
};

}  // namespace detail

template <class T>
class [[nodiscard]] Task {
 public:
  using promise_type = detail::TaskPromise<T>;
  using Handle = std::coroutine_handle<promise_type>;

  Task() = default;
  explicit Task(Handle h) noexcept : h_(h) {}
  Task(Task&& o) noexcept : h_(std::exchange(o.h_, {})) {}
  Task& operator=(Task&& o) noexcept {
    if (this != &o) {
      destroy();
      h_ = std::exchange(o.h_, {});
    }
    return *this;
  }
  Task(const Task&) = delete;
  Task& operator=(const Task&) = delete;
  ~Task() { destroy(); }

  // Awaited from another coroutine: start this one, resume the caller at its end.
  bool await_ready() const noexcept { return !h_ || h_.done(); }
  std::coroutine_handle<> await_suspend(std::coroutine_handle<> caller) noexcept {
    h_.promise().continuation = caller;
    return h_;
  }
  T await_resume() { return h_.promise().take(); }

  /// Top level: runs the coroutine until it first suspends or completes.
  void start() { h_.resume(); }
  bool valid() const noexcept { return static_cast<bool>(h_); }
  bool done() const noexcept { return h_ && h_.done(); }
  /// The result (or the exception it threw) of a completed task.
  T result() { return h_.promise().take(); }
  /// Runs a task whose awaitables never suspend (a blocking transport) to its end.
  T run_blocking() {
    start();
    if (!h_.done()) std::terminate();  // a blocking transport suspended: a programming error
    return result();
  }

 private:
  void destroy() noexcept {
    if (h_) h_.destroy();
    h_ = {};
  }
  Handle h_{};
};

namespace detail {
template <class T>
Task<T> TaskPromise<T>::get_return_object() noexcept {
  return Task<T>(std::coroutine_handle<TaskPromise<T>>::from_promise(*this));
}
inline Task<void> TaskPromise<void>::get_return_object() noexcept {
  return Task<void>(std::coroutine_handle<TaskPromise<void>>::from_promise(*this));
}
}  // namespace detail

}  // namespace radixk
