// The grasp tester's stages, in the order a grasp goes through them (GraspTester::run() calls them one
// after the other; each can also be run alone on a workspace set up by hand):
//   place            back off along -approach until the open hand is clear of the object
//   approach         conservative advancement of the palm along its approach until a link touches
//   close            the finger DOFs close at their velocities, with breakaway, until each is stopped
//   collect_contacts every link within the threshold: feature pairs (detail/contact_search.hpp),
//                    merged and reduced to patch corners (detail/contact_patch.hpp)
//   score            epsilon and volume of the contacts, and the final status
// A stage reads the immutable TesterModel, moves the hand in the Workspace and writes its numbers into
// the GraspResult; it returns the grasp's status when it ends the test, nothing when the next stage runs.
// Distances come from the model's back-end (detail/distance_backend.hpp).
#pragma once

#include <optional>

#include "detail/tester_model.hpp"
#include "sqgrasp/grasp_tester.hpp"

namespace sqgrasp::detail {

/// Backs the palm off in steps of options.backoff_step (result.backoff) until no link collides with
/// the object. StartInCollision past options.max_backoff.
std::optional<GraspStatus> place(const TesterModel& m, Workspace& ws, GraspResult& result);

/// Moves the palm from ws.start (less result.backoff) along ws.approach until some link is closer
/// than the contact threshold (result.approach_distance). NoContact when the hand passes the object's
/// bounding sphere, StepLimit past options.max_iterations.
std::optional<GraspStatus> approach(const TesterModel& m, Workspace& ws, GraspResult& result);

/// Closes the fingers from ws.state until every DOF is stopped or at its limit (result.close_iterations).
/// A link touching the object while its closing motion pushes into it, or touching another link,
/// stops its joints (breakaway). StepLimit past options.max_iterations.
std::optional<GraspStatus> close(const TesterModel& m, Workspace& ws, GraspResult& result);

/// result.contacts, link_mask and min_gap at the current configuration.
void collect_contacts(const TesterModel& m, Workspace& ws, GraspResult& result);

/// result.quality and volume (if the options ask for them); Ok when a finger link touches the object,
/// NoFingerContact when only the palm does.
GraspStatus score(const TesterModel& m, GraspResult& result);

/// Copies the final configuration into `result` and sets its status.
GraspResult& finish(const Workspace& ws, GraspStatus status, GraspResult& result);

/// Does link b collide with the object at ws.poses[b] (surfaces crossing, or one solid inside the other)?
bool link_collides_with_object(const TesterModel& m, const Workspace& ws, int b);

}  // namespace sqgrasp::detail
