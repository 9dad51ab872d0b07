#pragma once
// Input checks shared by nodes: a failed check is counted on STATUS with its reason and the
// message is dropped.
#include <tandem/pose_t.hpp>
#include <tandem/status.hpp>
#include <tandem/time.hpp>
#include <tandem/validate.hpp>

#include <string>

namespace tandem {

// Time sanity of one stream. A utime that does not increase, that jumps far ahead of the
// stream's last accepted one, or that is far ahead of the host's clock is dropped — but one bad
// stamp cannot freeze the stream for good: a run of samples that agree with each other (each
// a little after the previous) re-anchors it, so a source whose clock really jumped (restarted,
// or the bad stamp came first) is followed again after `reanchor_after` samples.
class UtimeGate {
 public:
  enum class Verdict { Accept, Reanchor, Reject };
  struct Params {
    double max_jump_s = 10;    // ahead of the last accepted sample
    double max_ahead_s = 2;    // ahead of the host clock (live: wall; replay and sim: the event's time)
    int reanchor_after = 10;   // consistent samples that re-anchor a stream
    bool allow_equal = false;  // repeated stamps are valid (a stale fix delivered again)
  };
  UtimeGate(std::string channel, Params p) : channel_(std::move(channel)), p_(p) {}
  explicit UtimeGate(std::string channel) : UtimeGate(std::move(channel), Params{}) {}

  // `now` = host time. On Reject, *why says why (for STATUS).
  Verdict admit(Utime t, Utime now, std::string* why) {
    if (t <= 0) return reject(why, "utime not positive");
    if (now > 0 && t - now > from_seconds(p_.max_ahead_s)) return reject(why, "utime ahead of the clock");
    const bool backwards = last_ && (p_.allow_equal ? t < last_ : t <= last_);
    const bool jump = last_ && t - last_ > from_seconds(p_.max_jump_s);
    if (!last_ || (!backwards && !jump)) {
      last_ = t;
      run_ = 0;
      return Verdict::Accept;
    }
    // a run that agrees with itself takes over
    run_ = run_last_ && t > run_last_ && t - run_last_ <= from_seconds(p_.max_jump_s) ? run_ + 1 : 1;
    run_last_ = t;
    if (run_ >= p_.reanchor_after) {
      last_ = t;
      run_ = 0;
      ++reanchored_;
      return Verdict::Reanchor;
    }
    return reject(why, backwards ? "utime not increasing" : "utime jumps ahead");
  }
  // Accept or Reanchor; counts the drop and the re-anchoring on `status`.
  bool admit(Utime t, Utime now, StatusCounters& status) {
    std::string why;
    const Verdict v = admit(t, now, &why);
    if (v == Verdict::Reject) status.drop_bad_input(why);
    if (v == Verdict::Reanchor) status.count(channel_ + ": time re-anchored");
    return v != Verdict::Reject;
  }
  Utime last() const { return last_; }
  int64_t reanchored() const { return reanchored_; }

 private:
  Verdict reject(std::string* why, const char* reason) {
    if (why) *why = channel_ + ": " + reason;
    return Verdict::Reject;
  }
  std::string channel_;
  Params p_;
  Utime last_ = 0, run_last_ = 0;
  int run_ = 0;
  int64_t reanchored_ = 0;
};

// Messages lost on the way (a full LCM queue, the kernel's socket buffer), from the source's
// sequence counter: each gap is counted on STATUS as "<channel>: messages lost".
class SeqGapCounter {
 public:
  explicit SeqGapCounter(std::string channel) : name_(std::move(channel) + ": messages lost") {}
  void see(int32_t seq, StatusCounters& status) {
    if (have_ && seq > last_ && static_cast<int64_t>(seq) - last_ - 1 < 1000000) {
      const int64_t lost = static_cast<int64_t>(seq) - last_ - 1;
      if (lost > 0) status.count(name_, lost);
    }
    // a source that restarts (counter back to 0) simply starts over
    have_ = true;
    last_ = seq;
  }

 private:
  std::string name_;
  bool have_ = false;
  int32_t last_ = 0;
};

// A pose stream (GROUND_TRUTH, WHEEL_ODOMETRY): finite values, sane utime.
class PoseStreamCheck {
 public:
  explicit PoseStreamCheck(std::string channel) : channel_(channel), gate_(std::move(channel)) {}
  bool accept(const pose_t& m, Utime now, StatusCounters& status) {
    if (!all_finite(m.position) || !all_finite(m.orientation) || !all_finite(m.velocity) ||
        !all_finite(m.acceleration) || !all_finite(m.angular_velocity)) {
      status.drop_bad_input(channel_ + ": non-finite value");
      return false;
    }
    return gate_.admit(m.utime, now, status);
  }

 private:
  std::string channel_;
  UtimeGate gate_;
};

}  // namespace tandem
