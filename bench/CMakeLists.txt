# Benchmarks (see README.md). Built with the project, so CI compiles them with its warnings;
# never installed, not registered as tests: run them by hand on a quiet machine.

# sampling_bench: Google Benchmark of the cost of LightSet::sample + LightSet::pdf per density.
add_executable(sampling_bench sampling_bench.cpp)
target_link_libraries(sampling_bench PRIVATE directlight::directlight benchmark::benchmark
                      dl_warnings)

# sampling_variance: variance, cost and efficiency of the one-sample irradiance estimate per
# density, in frontal, grazing, near and far configurations, against closed forms.
add_executable(sampling_variance sampling_variance.cpp)
target_link_libraries(sampling_variance PRIVATE directlight::directlight dl_warnings)
# The default scene for the shadow-ray cost.
target_compile_definitions(sampling_variance PRIVATE DL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# ray_rate: the raw Embree ray rate of a scene (camera ray + one shadow ray per hit, 1 and 2
# threads), against which bench/figures.py sets dlrender's rays per second.
add_executable(ray_rate ray_rate.cpp)
target_link_libraries(ray_rate PRIVATE directlight::directlight dl_warnings)

# alpha_bench: Google Benchmark of the cost of DirectLighting::alphas per strategy (ns per
# shading point) on cornell32 and sunroom, including `fitted` with few and with all features.
add_executable(alpha_bench alpha_bench.cpp)
target_link_libraries(alpha_bench PRIVATE directlight::directlight benchmark::benchmark dl_warnings)
target_compile_definitions(alpha_bench PRIVATE DL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# light_sampler_bench: Google Benchmark of LightSampler::sample per strategy from 64 to 65,536
# luminaires (ns per choice), and of the light tree's build up to 2^20 triangles.
add_executable(light_sampler_bench light_sampler_bench.cpp)
target_link_libraries(light_sampler_bench PRIVATE directlight::directlight benchmark::benchmark TBB::tbb
                      dl_warnings)
