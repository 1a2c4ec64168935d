// The pose-deadline parts of admission: the capture clock and the per-session turn budget.
#include "server/admission.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace geoloc {
namespace {

TEST(CaptureClock, RealTimeKeyframesAreDueOnArrivalAndLateOnesShowTheirDelay) {
  CaptureClock clock;
  // Timestamps on the client's clock (100 s epoch), arrivals on the server's (5,000 s).
  EXPECT_DOUBLE_EQ(clock.Due(100.0, 5000.0), 5000.0);
  EXPECT_DOUBLE_EQ(clock.Due(101.0, 5001.0), 5001.0);   // on time: due when it arrived
  // Arrives 0.7 s late (the server held the stream): still due at 5,002, so lateness shows.
  EXPECT_DOUBLE_EQ(clock.Due(102.0, 5002.7), 5002.0);
}

TEST(CaptureClock, ReplayFasterThanRealTimeIsNeverLateAndBackwardTimestampsReAnchor) {
  CaptureClock clock;
  clock.Due(0.0, 10.0);
  // Ten 1-s keyframes sent within 0.1 s: each is due in the future (lateness negative).
  for (int k = 1; k <= 10; ++k) {
    const double received = 10.0 + 0.01 * k;
    EXPECT_GT(clock.Due(k, received), received + 0.9 * k);
  }
  // A VO restart sends timestamps back to 0: the clock re-anchors on that keyframe.
  EXPECT_DOUBLE_EQ(clock.Due(0.0, 30.0), 30.0);
  EXPECT_DOUBLE_EQ(clock.Due(1.0, 31.0), 31.0);
}

TEST(TurnBudget, DegradesWhenLatenessPlusExpectedTurnPassesTheDeadline) {
  AdmissionOptions options;
  options.pose_deadline_ms = 800;
  options.max_queue_wait_ms = 0;  // the lateness rule alone
  TurnBudget budget;
  EXPECT_EQ(budget.ExpectedMs(), 0);
  EXPECT_TRUE(budget.DegradeReason(options, 0, 790).empty());   // nothing learnt yet
  EXPECT_FALSE(budget.DegradeReason(options, 0, 810).empty());
  for (int i = 0; i < 50; ++i) budget.AddEngineTurn(200);      // a steady 200 ms turn
  EXPECT_NEAR(budget.ExpectedMs(), 200, 1e-6);
  EXPECT_TRUE(budget.DegradeReason(options, 0, 590).empty());   // 590 + 200 <= 800
  const std::string reason = budget.DegradeReason(options, 0, 610);
  EXPECT_NE(reason.find("610 ms behind its capture clock"), std::string::npos) << reason;
  EXPECT_NE(reason.find("admission.pose_deadline_ms 800"), std::string::npos) << reason;
  // Jittery turns widen the margin: mean 200 with a 100 ms mean deviation -> about 400.
  TurnBudget jittery;
  for (int i = 0; i < 200; ++i) jittery.AddEngineTurn(i % 2 == 0 ? 100 : 300);
  EXPECT_GT(jittery.ExpectedMs(), 330);
  EXPECT_LT(jittery.ExpectedMs(), 450);
  EXPECT_FALSE(jittery.DegradeReason(options, 0, 500).empty());
  EXPECT_TRUE(budget.DegradeReason(options, 0, 500).empty());
}

TEST(TurnBudget, PlanCountsTheEngineTurnsAheadOnTheLanes) {
  AdmissionOptions options;
  options.pose_deadline_ms = 800;
  TurnBudget budget;
  for (int i = 0; i < 50; ++i) budget.AddEngineTurn(200);  // a steady 200 ms turn
  const TurnBudget& server = budget;  // every session's turns alike
  // A free lane: only lateness + the own turn count (600 ms of lateness left).
  EXPECT_TRUE(budget.PlanReason(options, 0, 0, 2, server).empty());
  EXPECT_TRUE(budget.PlanReason(options, 590, 1, 2, server).empty());
  EXPECT_FALSE(budget.PlanReason(options, 610, 1, 2, server).empty());
  // 2 lanes busy, 2 more queued: (4 - 2 + 1) / 2 = 1.5 turns = 300 ms of wait.
  EXPECT_TRUE(budget.PlanReason(options, 290, 4, 2, server).empty());
  const std::string reason = budget.PlanReason(options, 310, 4, 2, server);
  EXPECT_NE(reason.find("4 engine turns are queued or running on 2 lanes"), std::string::npos)
      << reason;
  EXPECT_NE(reason.find("about 300 ms of wait"), std::string::npos) << reason;
  // On time but 8 turns ahead on 2 lanes (3.5 turns, 700 ms): past the 600 ms left.
  EXPECT_FALSE(budget.PlanReason(options, 0, 8, 2, server).empty());
  // Early keyframes (a replay ahead of its clock) bank their lead.
  EXPECT_TRUE(budget.PlanReason(options, -2000, 8, 2, server).empty());
  // The rule is off with the deadline off.
  options.pose_deadline_ms = 0;
  EXPECT_TRUE(budget.PlanReason(options, 5000, 100, 2, server).empty());
  options.pose_deadline_ms = 800;
  // Before any engine turn finished on the server, a free lane admits, a queue does not.
  EXPECT_TRUE(TurnBudget().PlanReason(options, 0, 1, 2, TurnBudget()).empty());
  EXPECT_FALSE(TurnBudget().PlanReason(options, 0, 2, 2, TurnBudget()).empty());
  EXPECT_TRUE(TurnBudget().PlanReason(options, -500, 8, 2, TurnBudget()).empty());  // replay
  // A session's first keyframe, before it ran a turn, takes the server's turn time for its own:
  // 8 turns ahead (700 ms) are too many for it too.
  EXPECT_FALSE(TurnBudget().PlanReason(options, 0, 8, 2, server).empty());
  EXPECT_TRUE(TurnBudget().PlanReason(options, 0, 1, 2, server).empty());
}

TEST(TurnBudget, ASlowEngineOnAnIdleServerStillRunsAndZeroTurnsTheRuleOff) {
  AdmissionOptions options;
  options.pose_deadline_ms = 800;
  options.max_queue_wait_ms = 0;
  TurnBudget slow;
  for (int i = 0; i < 20; ++i) slow.AddEngineTurn(1500);  // alone past the deadline
  EXPECT_TRUE(slow.DegradeReason(options, 0, 30).empty());   // on time: runs
  EXPECT_TRUE(slow.DegradeReason(options, 0, 400).empty());  // half the deadline late: runs
  EXPECT_FALSE(slow.DegradeReason(options, 0, 401).empty());
  options.pose_deadline_ms = 0;
  EXPECT_TRUE(slow.DegradeReason(options, 0, 1e6).empty());
}

TEST(TurnBudget, WaitingBehindOtherSessionsDegradesWhateverTheClock) {
  AdmissionOptions options;
  options.pose_deadline_ms = 0;
  options.max_queue_wait_ms = 1000;
  TurnBudget budget;
  EXPECT_TRUE(budget.DegradeReason(options, 999, -5000).empty());
  const std::string reason = budget.DegradeReason(options, 1200, -5000);
  EXPECT_NE(reason.find("waited 1200 ms for a worker"), std::string::npos) << reason;
}

TEST(LogThrottle, OneLinePerPeriodWithTheCountSuppressed) {
  LogThrottle throttle(std::chrono::milliseconds(200));
  uint64_t suppressed = 99;
  EXPECT_TRUE(throttle.Allow(&suppressed));
  EXPECT_EQ(suppressed, 0u);
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(throttle.Allow(&suppressed));
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  EXPECT_TRUE(throttle.Allow(&suppressed));
  EXPECT_EQ(suppressed, 5u);
}

TEST(AdmissionOptions, RefusesBadDeadlineAndIngestThreads) {
  AdmissionOptions options;
  EXPECT_TRUE(options.Validate().ok());
  options.pose_deadline_ms = -1;
  EXPECT_FALSE(options.Validate().ok());
  options.pose_deadline_ms = 800;
  options.ingest_threads = 0;
  EXPECT_FALSE(options.Validate().ok());
}

TEST(AdmissionOptions, ReservedLanesAndBackgroundNiceHaveBounds) {
  AdmissionOptions options;
  EXPECT_EQ(options.reserved_engine_lanes, 1);
  EXPECT_EQ(options.background_nice, 10);
  options.reserved_engine_lanes = -1;
  EXPECT_FALSE(options.Validate().ok());
  options.reserved_engine_lanes = 0;  // none kept: allowed
  EXPECT_TRUE(options.Validate().ok());
  options.background_nice = 20;  // beyond Linux's 19
  const absl::Status status = options.Validate();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("admission.background_nice"), std::string::npos) << status;
  options.background_nice = -5;  // raising priority is not what this is for
  EXPECT_FALSE(options.Validate().ok());
  options.background_nice = 0;  // off
  EXPECT_TRUE(options.Validate().ok());
}

}  // namespace
}  // namespace geoloc
