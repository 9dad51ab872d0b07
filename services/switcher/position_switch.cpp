#include "position_switch.hpp"

#include <algorithm>
#include <cmath>

namespace tandem::switcher {

const char* to_string(Source s) {
  switch (s) {
    case Source::None:
      return "NONE";
    case Source::Vision:
      return "VISION";
    case Source::Ekf:
      return "EKF";
  }
  return "?";
}

const char* to_string(SwitchReason r) {
  switch (r) {
    case SwitchReason::Lost:
      return "lost";
    case SwitchReason::Stale:
      return "stale";
    case SwitchReason::Rejected:
      return "rejected";
    case SwitchReason::Reacquired:
      return "reacquired";
    case SwitchReason::EkfUnusable:
      return "ekf unusable";
    case SwitchReason::EkfUsable:
      return "ekf usable";
  }
  return "?";
}

PositionSwitch::PositionSwitch(const SwitchParams& p) : p_(p), z_(p.table_z_m) {}

bool PositionSwitch::ekf_at(Utime t, Eigen::Vector2d* E, Eigen::Vector2d* S) const {
  if (history_.empty() || !ekf_) return false;
  const Sample& last = history_.back();
  if (t >= last.t) {
    // a little past the newest sample (an image stamped after the EKF's latest state)
    const double dt = to_seconds(t - last.t);
    if (dt > p_.vision_timeout_s) return false;
    *E = last.E + ekf_->velocity * dt;
    *S = last.S + ekf_->velocity * dt;
    return true;
  }
  if (t < history_.front().t) return false;
  auto it = std::lower_bound(history_.begin(), history_.end(), t, [](const Sample& s, Utime u) { return s.t < u; });
  if (it->t == t || it == history_.begin()) {
    *E = it->E;
    *S = it->S;
    return true;
  }
  const Sample& a = *std::prev(it);
  const double w = static_cast<double>(t - a.t) / static_cast<double>(it->t - a.t);
  *E = a.E + w * (it->E - a.E);
  *S = a.S + w * (it->S - a.S);
  return true;
}

bool PositionSwitch::ekf_fresh(Utime t) const { return ekf_ && to_seconds(t - ekf_->utime) <= p_.ekf_timeout_s; }

bool PositionSwitch::vision_fresh(Utime t) const {
  return anchor_ && last_result_detected_ && to_seconds(t - last_result_utime_) <= p_.vision_timeout_s &&
         to_seconds(t - anchor_->t) <= p_.vision_timeout_s;
}

std::optional<Eigen::Vector2d> PositionSwitch::predicted_at(Utime t) const {
  Eigen::Vector2d E, S;
  const bool covered = ekf_at(t, &E, &S);
  switch (source_) {
    case Source::Vision:
      if (anchor_ && anchor_->A && covered) return Eigen::Vector2d(S + *anchor_->A);
      if (anchor_) return Eigen::Vector2d(anchor_->p.head<2>() + vision_velocity_ * to_seconds(t - anchor_->t));
      return std::nullopt;
    case Source::Ekf:
      if (covered) return Eigen::Vector2d(E + offset_);
      return std::nullopt;
    case Source::None:
      break;
  }
  return std::nullopt;  // nothing to agree with
}

void PositionSwitch::accept_detection(const VisionInput& v, const Eigen::Vector2d* S_at) {
  Anchor a{v.utime, v.position, std::nullopt};
  if (S_at) a.A = Eigen::Vector2d(v.position.head<2>() - *S_at);
  if (anchor_) {
    const double dt = to_seconds(v.utime - anchor_->t);
    if (dt > 0 && dt <= 0.5) {
      const Eigen::Vector2d vel = (v.position.head<2>() - anchor_->p.head<2>()) / dt;
      const double k = 1 - std::exp(-dt / std::max(p_.anchor_smoothing_s, 1e-3));
      vision_velocity_ += k * (vel - vision_velocity_);
    } else {
      vision_velocity_.setZero();
    }
    if (a.A && A_lp_ && anchor_->A && dt > 0 && dt <= 0.5) {
      const double k = p_.anchor_smoothing_s > 0 ? 1 - std::exp(-dt / p_.anchor_smoothing_s) : 1.0;
      *A_lp_ += k * (*a.A - *A_lp_);
    } else {
      A_lp_ = a.A;
    }
  } else {
    A_lp_ = a.A;
  }
  anchor_ = a;
  z_ = v.position.z();
}

std::optional<SwitchOutput> PositionSwitch::on_vision(const VisionInput& v) {
  last_result_utime_ = v.utime;
  last_result_detected_ = v.detected;
  if (!v.detected) {
    ++c_.not_detected;
    good_run_ = 0;
    reacquired_ = false;
    disagree_run_ = 0;
  } else {
    ++c_.detections;
    Eigen::Vector2d E, S;
    const bool covered = ekf_at(v.utime, &E, &S);
    const std::optional<Eigen::Vector2d> pred = predicted_at(v.utime);
    const double sigma = ekf_ ? std::sqrt(std::max(0.0, ekf_->position_var)) : 0.0;
    const double gate = std::max(p_.agree_gate_m, p_.agree_sigmas * sigma);
    const bool agree = !pred || (v.position.head<2>() - *pred).norm() <= gate;
    if (agree) {
      accept_detection(v, covered ? &S : nullptr);
      disagree_run_ = 0;
      last_disagree_A_.reset();
      last_disagree_p_.reset();
      if (source_ != Source::Vision && ++good_run_ >= p_.reacquire_frames) reacquired_ = true;
    } else {
      ++c_.vision_rejected;
      good_run_ = 0;
      // do the disagreeing detections agree with each other? (then the estimate is what is wrong)
      bool consistent = false;
      if (covered && last_disagree_A_) {
        consistent = ((v.position.head<2>() - S) - *last_disagree_A_).norm() <= p_.consistency_m;
      } else if (!covered && last_disagree_p_) {
        const double dt = to_seconds(v.utime - last_disagree_t_);
        consistent = (v.position.head<2>() - last_disagree_p_->head<2>() - vision_velocity_ * dt).norm() <=
                     p_.consistency_m + 0.5 * dt;  // no EKF motion to compare: allow robot speed
      }
      disagree_run_ = consistent ? disagree_run_ + 1 : 1;
      if (covered)
        last_disagree_A_ = Eigen::Vector2d(v.position.head<2>() - S);
      else
        last_disagree_A_.reset();
      last_disagree_p_ = v.position;
      last_disagree_t_ = v.utime;
      if (disagree_run_ >= p_.override_frames) {
        ++c_.vision_overrides;
        anchor_.reset();  // no smoothing across the disagreement
        A_lp_.reset();
        accept_detection(v, covered ? &S : nullptr);
        disagree_run_ = 0;
        if (source_ != Source::Vision) reacquired_ = true;
      }
    }
  }
  // vision alone: answered here only while the EKF is silent
  if (ekf_fresh(v.utime) || (last_ekf_utime_ && to_seconds(v.utime - last_ekf_utime_) <= p_.ekf_timeout_s))
    return std::nullopt;
  ++c_.outputs_without_ekf;
  return output(v.utime);
}

std::optional<SwitchOutput> PositionSwitch::on_tick(Utime t) {
  if (!last_ekf_utime_ && !last_result_utime_) return std::nullopt;  // nothing heard yet
  if (last_ekf_utime_ && to_seconds(t - last_ekf_utime_) <= p_.ekf_timeout_s) return std::nullopt;
  if (vision_fresh(t)) return std::nullopt;  // detections answer on their own
  ++c_.outputs_without_ekf;
  return output(t);
}

void PositionSwitch::switch_to(Source s, SwitchReason why, Utime t) {
  if (s == source_) return;
  ++c_.switches;
  switch (why) {
    case SwitchReason::Lost:
      ++c_.to_ekf_lost;
      break;
    case SwitchReason::Stale:
      ++c_.to_ekf_stale;
      break;
    case SwitchReason::Rejected:
      ++c_.to_ekf_rejected;
      break;
    case SwitchReason::Reacquired:
      ++c_.to_vision_reacquired;
      break;
    case SwitchReason::EkfUnusable:
    case SwitchReason::EkfUsable:
      break;
  }
  if (s == Source::None) ++c_.to_none;
  if (source_ == Source::None) ++c_.from_none;
  last_reason_ = std::string(to_string(source_)) + " -> " + to_string(s) + " (" + to_string(why) + ")";

  Eigen::Vector2d E, S;
  const bool covered = ekf_fresh(t) && ekf_at(t, &E, &S);
  if (s == Source::Ekf) {
    have_offset_ = false;
    offset_.setZero();
    if (source_ == Source::Vision && covered) {
      // freeze the vision-minus-EKF offset: E + O continues the vision output without a step
      if (blend_start_ == 0 && A_lp_)
        offset_ = *A_lp_ - (E - S);
      else
        offset_ = last_position_.head<2>() - E;  // mid-blend or vision alone: exactly continuous
      have_offset_ = true;
    }
    blend_start_ = 0;
  } else if (s == Source::Vision) {
    blend_start_ = 0;
    if (source_ == Source::Ekf && covered && p_.blend_s > 0) {
      // the EKF-side estimate at the switch, carried on by the smooth displacement S (so the
      // EKF's correction jumps during the blend do not reach the output)
      blend_start_ = t;
      // from the previous output, so that an EKF correction landing on this very sample does not step
      blend_from_ = last_S_ ? Eigen::Vector2d(last_position_.head<2>() - *last_S_) : Eigen::Vector2d(E + offset_ - S);
    }
    reacquired_ = false;
    good_run_ = 0;
  } else {
    blend_start_ = 0;
  }
  source_ = s;
}

void PositionSwitch::decide(Utime t) {
  const bool ekf_ok = ekf_fresh(t);
  const bool vision_ok = vision_fresh(t);
  switch (source_) {
    case Source::Vision:
      if (!vision_ok) {
        SwitchReason why = !last_result_detected_                                     ? SwitchReason::Lost
                           : to_seconds(t - last_result_utime_) > p_.vision_timeout_s ? SwitchReason::Stale
                                                                                      : SwitchReason::Rejected;
        switch_to(ekf_ok ? Source::Ekf : Source::None, why, t);
      }
      break;
    case Source::Ekf:
      if (vision_ok && reacquired_)
        switch_to(Source::Vision, SwitchReason::Reacquired, t);
      else if (!ekf_ok)
        switch_to(Source::None, SwitchReason::EkfUnusable, t);
      break;
    case Source::None:
      if (vision_ok && reacquired_)
        switch_to(Source::Vision, SwitchReason::Reacquired, t);
      else if (ekf_ok)
        switch_to(Source::Ekf, SwitchReason::EkfUsable, t);
      break;
  }
}

SwitchOutput PositionSwitch::vision_only(Utime t) {
  SwitchOutput o;
  const double dt = std::clamp(to_seconds(t - anchor_->t), 0.0, p_.vision_timeout_s);
  o.position = anchor_->p;
  o.position.head<2>() += vision_velocity_ * dt;
  o.velocity.head<2>() = vision_velocity_;
  return o;
}

SwitchOutput PositionSwitch::output(Utime t) {
  decide(t);
  SwitchOutput o;
  Eigen::Vector2d E, S;
  const bool covered = ekf_fresh(t) && ekf_at(t, &E, &S);
  switch (source_) {
    case Source::Vision: {
      if (anchor_->A && covered) {
        o.position = Eigen::Vector3d(0, 0, z_);
        o.position.head<2>() = S + *anchor_->A;  // the last image carried forward by the EKF's motion
        o.velocity.head<2>() = ekf_->velocity;
      } else {
        o = vision_only(t);
      }
      o.vision_weight = 1;
      if (blend_start_) {
        const double w = to_seconds(t - blend_start_) / p_.blend_s;
        if (w >= 1 || !covered) {
          blend_start_ = 0;
        } else {
          o.position.head<2>() = (1 - w) * (S + blend_from_) + w * o.position.head<2>();
          o.vision_weight = std::max(0.0, w);
          o.offset = o.position.head<2>() - E;
        }
      }
      o.age_s = to_seconds(t - anchor_->t);
      break;
    }
    case Source::Ekf:
      o.position = Eigen::Vector3d(E.x() + offset_.x(), E.y() + offset_.y(), z_);
      o.velocity.head<2>() = ekf_->velocity;
      o.offset = offset_;
      o.age_s = ekf_->last_fix_utime > 0 ? to_seconds(t - ekf_->last_fix_utime) : to_seconds(t - ekf_->utime);
      break;
    case Source::None: {
      o.position = last_position_;
      Utime newest = anchor_ ? anchor_->t : 0;
      if (ekf_ && ekf_->last_fix_utime > newest) newest = ekf_->last_fix_utime;
      o.age_s = newest ? to_seconds(t - newest) : 0;
      break;
    }
  }
  o.utime = t;
  o.source = source_;
  o.switches = static_cast<int32_t>(c_.switches);
  last_position_ = o.position;
  last_S_.reset();
  if (covered) last_S_ = S;
  return o;
}

SwitchOutput PositionSwitch::on_ekf(const EkfInput& e) {
  ++c_.ekf_samples;
  last_ekf_utime_ = e.utime;
  if (!e.running) {
    // never used: forget its history; S resumes when it runs again, and anchors are re-made then
    ++c_.ekf_unusable;
    history_.clear();
    ekf_.reset();
    return output(e.utime);
  }
  const bool resumed = !ekf_ || to_seconds(e.utime - ekf_->utime) > 0.5;
  if (resumed) {
    history_.clear();
    if (anchor_) anchor_->A.reset();  // S did not follow the gap: the anchor no longer applies
    A_lp_.reset();
  } else {
    const double dt = to_seconds(e.utime - ekf_->utime);
    S_ += 0.5 * (ekf_->velocity + e.velocity) * dt;
    // the offset fades only while fixes keep correcting the EKF (in a blackout it still holds)
    if (source_ == Source::Ekf && have_offset_ && e.last_fix_utime > 0 &&
        to_seconds(e.utime - e.last_fix_utime) <= p_.fix_gap_s && p_.offset_fade_s > 0)
      offset_ *= std::exp(-dt / p_.offset_fade_s);
  }
  if (reacquisitions_ >= 0 && e.reacquisitions != reacquisitions_) {
    // the EKF reset itself to the fixes: its position jumped, the frozen offset no longer applies
    ++c_.offset_resets;
    offset_.setZero();
    have_offset_ = false;
  }
  reacquisitions_ = e.reacquisitions;
  ekf_ = e;
  history_.push_back({e.utime, e.position, S_});
  const Utime keep = from_seconds(p_.history_s);
  while (history_.size() > 2 && e.utime - history_.front().t > keep) history_.pop_front();
  return output(e.utime);
}

}  // namespace tandem::switcher
