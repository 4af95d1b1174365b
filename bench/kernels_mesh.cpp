#include <benchmark/benchmark.h>

#include "modeling/mesh/mesh_info.h"
#include "modeling/mesh/primitives.h"

namespace {

void BM_MeshInfoIcosphere(benchmark::State& state) {
  const auto mesh = sb::modeling::make_icosphere(1.0, static_cast<int>(state.range(0)));
  for (auto _ : state) {
    benchmark::DoNotOptimize(sb::modeling::compute_mesh_info(mesh));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<long>(mesh.n_faces()));
}
BENCHMARK(BM_MeshInfoIcosphere)->Arg(4)->Arg(6);

}  // namespace
