// Cost of the pure parts, per call: the control law, one whole daemon cycle on an in-process bus
// (decode, watchdog, law, supervisor, encode), and the simulator per simulated second.
// Run: build/bin/boomdamp_bench_core  (Google Benchmark; scripts/bench runs it with the others)
#include <benchmark/benchmark.h>

#include "../daemon/loop_rig.hpp"
#include "boomdamp/control/controller.hpp"
#include "boomdamp/sim/plant.hpp"

namespace {

void BM_ControllerStep(benchmark::State& state) {
  boomdamp::control::DampingController ctl(boomdamp::control::default_params());
  boomdamp::control::Measurements m{170e3, 0.75, 30e6, 10e6, 3e6};
  ctl.step(m, {true, 0}, 0.002);
  double f = 0;
  for (auto _ : state) {
    m.rod_force_N = 170e3 + 1000 * std::sin(f += 0.01);
    benchmark::DoNotOptimize(ctl.step(m, {true, 0}, 0.002));
  }
}
BENCHMARK(BM_ControllerStep);

// One daemon cycle including the node's frames through the loopback bus (2 frames in, 1 out).
void BM_DaemonCycle(benchmark::State& state) {
  boomdamp::test::LoopRig rig("bench");
  rig.ticks(50);
  rig.loop().requests().damping_on.store(true);
  rig.ticks(10);
  for (auto _ : state) rig.tick();
  state.counters["period_fraction"] = benchmark::Counter(
      0.002, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_DaemonCycle);

// The default plant per simulated second, for 4, 8 and 16 elements per link; on the RK4
// reference (the default) and on the multirate integrator (issue 22: its speed-up, in one run).
void plant_second(benchmark::State& state, boomdamp::sim::Integrator integrator) {
  boomdamp::sim::PlantConfig p =
      boomdamp::sim::load_plant(std::string(BOOMDAMP_ASSETS) + "/plants/default.toml");
  p.structure.elements_per_link = static_cast<int>(state.range(0));
  p.integrator = integrator;
  boomdamp::sim::Plant plant(p);
  boomdamp::sim::PlantInputs in;
  for (auto _ : state) {
    for (int i = 0; i < 500; ++i) plant.step(0.002, in);
  }
  state.counters["realtime_factor"] =
      benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["modes"] = plant.model().n_modes();
}
void BM_PlantSecond(benchmark::State& state) {
  plant_second(state, boomdamp::sim::Integrator::kRk4);
}
BENCHMARK(BM_PlantSecond)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond);
void BM_PlantSecondMultirate(benchmark::State& state) {
  plant_second(state, boomdamp::sim::Integrator::kMultirate);
}
BENCHMARK(BM_PlantSecondMultirate)->Arg(8)->Unit(benchmark::kMillisecond);

// Assembling and reducing the FE model (at start and at every re-linearisation as C moves): the
// part of the simulator's cost that grows with the elements; the step's cost follows the modes.
void BM_ReduceModel(benchmark::State& state) {
  boomdamp::sim::PlantConfig p =
      boomdamp::sim::load_plant(std::string(BOOMDAMP_ASSETS) + "/plants/default.toml");
  p.structure.elements_per_link = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(boomdamp::sim::reduce(p, 0.0));
}
BENCHMARK(BM_ReduceModel)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
