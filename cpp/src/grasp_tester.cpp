#include "sqgrasp/grasp_tester.hpp"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <optional>
#include <string>
#include <stdexcept>
#include <thread>

#include "detail/tester_model.hpp"
#include "detail/tester_stages.hpp"

namespace sqgrasp {

const char* status_name(GraspStatus s) {
  switch (s) {
    case GraspStatus::Ok:
      return "ok";
    case GraspStatus::NoContact:
      return "no_contact";
    case GraspStatus::StartInCollision:
      return "start_in_collision";
    case GraspStatus::InvalidInput:
      return "invalid_input";
    case GraspStatus::StepLimit:
      return "step_limit";
    case GraspStatus::NoFingerContact:
      return "no_finger_contact";
  }
  return "unknown";
}

const char* distance_backend_name(DistanceBackendKind k) {
  switch (k) {
    case DistanceBackendKind::ExactParts:
      return "exact_parts";
    case DistanceBackendKind::FclReference:
      return "fcl_reference";
  }
  return "unknown";
}

Eigen::Isometry3d palm_pose_on_surface(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double roll,
                                       double standoff) {
  const Eigen::Vector3d z = -normal.normalized();
  Eigen::Vector3d y0 = Eigen::Vector3d::UnitZ() - z.z() * z;
  if (y0.norm() < 1e-9) y0 = Eigen::Vector3d::UnitX() - z.x() * z;  // at a pole
  y0.normalize();
  const Eigen::Vector3d y = std::cos(roll) * y0 + std::sin(roll) * z.cross(y0);
  Eigen::Matrix3d r;
  r.col(0) = y.cross(z);
  r.col(1) = y;
  r.col(2) = z;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = r;
  pose.translation() = point + standoff * normal.normalized();
  return pose;
}

Eigen::Isometry3d approach_frame(const HandModel& hand) {
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
  frame.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), hand.approach_direction())
                       .normalized()
                       .toRotationMatrix();
  frame.translation() = hand.approach_point();
  return frame;
}

Eigen::Isometry3d palm_pose_on_surface(const HandModel& hand, const Eigen::Vector3d& point,
                                       const Eigen::Vector3d& normal, double roll, double standoff) {
  const Eigen::Isometry3d surface = palm_pose_on_surface(point, normal, roll, standoff);
  // Exactly the Barrett's pose when the approach frame is the palm frame: no product, not even by identity.
  if (hand.approach_direction() == Eigen::Vector3d::UnitZ() && hand.approach_point() == Eigen::Vector3d::Zero())
    return surface;
  return surface * approach_frame(hand).inverse();
}

namespace {
// Python's repr of a float (shortest round trip, "1.0" for whole numbers), so C++ and Python report a
// value alike.
std::string repr(double v) {
  char buf[64];
  const auto end = std::to_chars(buf, buf + sizeof buf, v).ptr;
  std::string s(buf, end);
  if (std::isfinite(v) && s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

std::string bound(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

void check_range(const char* name, double v, double low, bool low_open, double high, const char* unit) {
  if (std::isfinite(v) && (low_open ? v > low : v >= low) && v <= high) return;
  throw std::invalid_argument(std::string(name) + " = " + repr(v) + " is out of range: allowed " + bound(low) +
                              (low_open ? " < " : " <= ") + name + " <= " + bound(high) + " (" + unit + ")");
}

void check_range(const char* name, int v, int low, int high) {
  if (v >= low && v <= high) return;
  throw std::invalid_argument(std::string(name) + " = " + std::to_string(v) + " is out of range: allowed " +
                              std::to_string(low) + " <= " + name + " <= " + std::to_string(high));
}
}  // namespace

void validate(const TesterOptions& o) {
  check_range("contact_threshold", o.contact_threshold, 0.0, true, 100.0, "mm");
  check_range("start_distance", o.start_distance, 0.0, false, 1e5, "mm");
  check_range("backoff_step", o.backoff_step, 0.0, true, 1e5, "mm");
  check_range("max_backoff", o.max_backoff, 0.0, false, 1e5, "mm");
  check_range("merge_distance", o.merge_distance, 0.0, false, 1e3, "mm");
  check_range("cone_edges", o.cone_edges, 3, 64);
  check_range("max_iterations", o.max_iterations, 1, 1000000000);
}

GraspTester::GraspTester(std::shared_ptr<const HandModel> hand, std::shared_ptr<const GraspObject> object,
                         TesterOptions options)
    : hand_(std::move(hand)), object_(std::move(object)), options_(options) {
  if (!hand_) throw std::invalid_argument("hand must not be null");
  if (!object_) throw std::invalid_argument("object must not be null");
  validate(options_);
  if (hand_->num_links() > 64) throw std::invalid_argument("hands with more than 64 links are not supported");
  model_ = std::make_unique<const detail::TesterModel>(hand_, object_, options_);
  mu_ = model_->mu;
}

GraspTester::~GraspTester() = default;

DistanceBackendKind GraspTester::distance_backend() const { return model_->distance->kind(); }

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

// The stages one after the other (detail/tester_stages.hpp), each timed; a stage that ends the test
// gives the status.
GraspResult GraspTester::run(const Eigen::Isometry3d& start, double spread) const {
  const detail::TesterModel& m = *model_;
  auto t0 = Clock::now();
  GraspResult result;
  detail::Workspace ws(m, start, spread);
  auto stage_done = [&](double& seconds) {
    seconds = seconds_since(t0);
    t0 = Clock::now();
  };
  std::optional<GraspStatus> end = detail::place(m, ws, result);
  stage_done(result.times.place);
  if (end) return detail::finish(ws, *end, result);
  end = detail::approach(m, ws, result);
  stage_done(result.times.approach);
  if (end) return detail::finish(ws, *end, result);
  end = detail::close(m, ws, result);
  stage_done(result.times.close);
  if (end) return detail::finish(ws, *end, result);
  detail::collect_contacts(m, ws, result);
  stage_done(result.times.contacts);
  const GraspStatus status = detail::score(m, result);
  stage_done(result.times.quality);
  return detail::finish(ws, status, result);
}

GraspResult GraspTester::test(const GraspRequest& r) const {
  if (!r.point.allFinite()) throw std::invalid_argument("point must be finite");
  if (!r.normal.allFinite() || r.normal.norm() < 1e-9)
    throw std::invalid_argument("normal must be finite and non-zero");
  if (std::abs(r.normal.norm() - 1.0) > 1e-6)
    throw std::invalid_argument("normal must be a unit vector (|n| within 1e-6 of 1)");
  if (!std::isfinite(r.roll)) throw std::invalid_argument("roll must be finite");
  if (!std::isfinite(r.spread)) throw std::invalid_argument("spread must be finite");
  return run(palm_pose_on_surface(*hand_, r.point, r.normal, r.roll, options_.start_distance), r.spread);
}

GraspResult GraspTester::test_pose(const Eigen::Isometry3d& palm_pose, double spread) const {
  if (!palm_pose.matrix().allFinite()) throw std::invalid_argument("palm_pose must be finite");
  const Eigen::Matrix3d r = palm_pose.linear();
  if ((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 || r.determinant() < 0.0)
    throw std::invalid_argument("palm_pose must be a rigid transform (orthonormal rotation, det +1)");
  if (!std::isfinite(spread)) throw std::invalid_argument("spread must be finite");
  return run(palm_pose, spread);
}

std::vector<GraspResult> GraspTester::test_many(const std::vector<GraspRequest>& requests, int threads) const {
  std::vector<GraspResult> out(requests.size());
  const int n = static_cast<int>(requests.size());
  int nt = threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  nt = std::max(1, std::min(nt, n));
  std::atomic<int> next{0};
  auto work = [&]() {
    for (int i = next++; i < n; i = next++) {
      try {
        out[i] = test(requests[i]);
      } catch (const std::exception&) {
        out[i] = GraspResult{};
        out[i].status = GraspStatus::InvalidInput;
      }
    }
  };
  if (nt == 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < nt; ++t) pool.emplace_back(work);
    for (auto& th : pool) th.join();
  }
  return out;
}

}  // namespace sqgrasp
