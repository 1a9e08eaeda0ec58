#pragma once
// Progress and cancellation of one long native call. The call runs with the GIL released;
// a Python thread watching it reads `done` / `total` and sets `stop` (Esc in Blender, Ctrl-C
// on the command line). Loops check `stop` per unit of work and finish early; the call then
// throws Cancelled, after giving back what it took.
#include <atomic>
#include <cstdint>
#include <exception>

namespace hyvol {

struct Progress {
    std::atomic<int64_t> done{0}, total{0};
    std::atomic<bool> stop{false};

    void begin(int64_t n) { total.fetch_add(n, std::memory_order_relaxed); }
    void advance(int64_t n = 1) { done.fetch_add(n, std::memory_order_relaxed); }
    bool stopped() const { return stop.load(std::memory_order_relaxed); }
};

struct Cancelled : std::exception {
    const char *what() const noexcept override { return "cancelled"; }
};

// The unit of work begins only while nobody asked to stop (a null Progress never stops).
inline bool keep_going(const Progress *p) { return p == nullptr || !p->stopped(); }
inline void advance(Progress *p, int64_t n = 1) { if (p) p->advance(n); }
inline void begin(Progress *p, int64_t n) { if (p) p->begin(n); }
inline void throw_if_stopped(const Progress *p) { if (p && p->stopped()) throw Cancelled(); }

}  // namespace hyvol
