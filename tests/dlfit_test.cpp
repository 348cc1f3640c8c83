// dlfit's fit (tools/dlfit/fit.h): recovery of known parameters from synthetic records, the
// objective against a direct computation, and what no data can move staying put.

#include "fit.h"

#include <directlight/alpha_model.h>
#include <directlight/error.h>
#include <directlight/reference_data.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace {

using dl::AlphaModel;
using dl::ReferenceData;
using dl::ReferenceEntry;

struct Synthetic {
  int records = 2000;
  int min_lights = 6, max_lights = 12;
  double sun_share = 0.3;        // records with a sun
  double undefined_share = 0.1;  // features marked undefined
  double idle_share = 0.1;       // luminaires that do not contribute
  int missing_feature = -1;      // a feature undefined on every luminaire
};

// Random positive features spread over a few decades, so that every exponent matters.
dl::LuminaireFeatures random_features(std::mt19937_64& rng, const Synthetic& s, bool sun) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  dl::LuminaireFeatures f;
  f.contributes = true;
  f.is_sun = sun;
  for (int k = 0; k < dl::kFeatureCount; ++k) {
    const bool sun_undefined =
        sun && (k == dl::kFeatureDistance || k == dl::kFeatureCosLuminaire || k == dl::kFeatureSolidAngle);
    if (sun_undefined || k == s.missing_feature || unit(rng) < s.undefined_share) {
      f.value[k] = dl::kUndefined;
      continue;
    }
    const bool cosine = k == dl::kFeatureCosReceiver || k == dl::kFeatureCosLuminaire;
    f.value[k] = static_cast<float>(cosine ? 0.05 + 0.95 * unit(rng) : std::exp(4.0 * unit(rng) - 2.0));
  }
  return f;
}

// Records whose counted second moments (dlfit::counted_moment at `spp`) are c_r alpha_i(theta*)^2:
// the minimizer of sum m / alpha over the simplex is alpha proportional to sqrt(m), so theta* is
// the objective's global minimum.
std::vector<ReferenceData> synthetic(const AlphaModel& truth, const Synthetic& s, std::uint64_t seed,
                                     int lights_per_file = 12, int spp = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  ReferenceData d;
  d.lights = static_cast<std::uint32_t>(lights_per_file);
  d.samples = 64;
  for (int r = 0; r < s.records; ++r) {
    const int n = s.min_lights + static_cast<int>(unit(rng) * (s.max_lights - s.min_lights + 1));
    const bool has_sun = unit(rng) < s.sun_share;
    std::vector<dl::LuminaireFeatures> f(d.lights);
    for (int i = 0; i < n; ++i) f[i] = random_features(rng, s, has_sun && i == 0);
    for (int i = 1; i < n; ++i)
      if (unit(rng) < s.idle_share) f[i] = dl::LuminaireFeatures{};
    std::vector<dl::LogFeatures> g(d.lights);
    std::vector<double> alpha(d.lights);
    dl::log_features(f, g);
    dl::fitted_alphas<double>(f, g, truth.theta.data(), alpha);
    const double c = std::exp(6.0 * unit(rng) - 3.0);
    d.points.push_back({0, r % 64, r / 64});
    for (std::uint32_t i = 0; i < d.lights; ++i) {
      ReferenceEntry e;
      e.features = f[i];
      if (f[i].contributes) {
        const double counted = c * alpha[i] * alpha[i];
        e.m1 = std::sqrt(counted) * unit(rng);
        e.m2 = counted + (1.0 - dlfit::choice_variance_share(spp)) * e.m1 * e.m1;
      }
      d.entries.push_back(e);
    }
  }
  return {d};
}

AlphaModel truth_model() {
  AlphaModel m;
  m.theta = {0.8, 0.3, -0.7, 0.5, 0.4, 0.6, 1.5, 0.2};  // estimate ... solid_angle, sun, floor
  return m;
}

// Independent samples (the plain second moment) unless a test says otherwise.
dlfit::FitOptions with_threads(int threads, int spp = 1) {
  dlfit::FitOptions o;
  o.threads = threads;
  o.spp = spp;
  return o;
}

double independent_objective(const std::vector<ReferenceData>& data, const AlphaModel& model) {
  return dlfit::objective(data, model, dlfit::Weighting::Absolute, 1);
}

std::string parameter_table(const AlphaModel& want, const AlphaModel& got) {
  std::string s;
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    s += std::string(dl::kParameterNames[k]) + ": want " + std::to_string(want.theta[k]) + " got " +
         std::to_string(got.theta[k]) + "\n";
  return s;
}

TEST(FitTest, RecoversKnownParameters) {
  const AlphaModel truth = truth_model();
  const auto data = synthetic(truth, Synthetic{}, 7);
  const dlfit::FitResult r = dlfit::fit(data, with_threads(2));
  EXPECT_TRUE(r.successful) << r.summary;
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    EXPECT_NEAR(r.model.theta[k], truth.theta[k], 1e-4)
        << dl::kParameterNames[k] << "\n" << parameter_table(truth, r.model) << r.summary;
  EXPECT_LE(r.after.objective, r.before.objective);
  // At theta* the objective is its lower bound sum_r (sum_i sqrt(m2_i))^2 = sum_r c_r.
  EXPECT_NEAR(r.after.objective, independent_objective(data, truth), 1e-9 * r.after.objective);
  for (bool h : r.held) EXPECT_FALSE(h);
}

// With strata (--spp 64) the objective counts m2 - (1 - 3/64) m1^2: records built so that this is
// c alpha(theta*)^2 give back theta*, and the same records fitted as independent samples do not.
TEST(FitTest, RecoversKnownParametersOfTheStratifiedObjective) {
  const AlphaModel truth = truth_model();
  const auto data = synthetic(truth, Synthetic{}, 7, 12, 64);
  const dlfit::FitResult r = dlfit::fit(data, with_threads(2, 64));
  EXPECT_TRUE(r.successful) << r.summary;
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    EXPECT_NEAR(r.model.theta[k], truth.theta[k], 1e-4)
        << dl::kParameterNames[k] << "\n" << parameter_table(truth, r.model) << r.summary;
  EXPECT_NEAR(r.after.objective, dlfit::objective(data, truth, dlfit::Weighting::Absolute, 64),
              1e-9 * r.after.objective);
  const dlfit::FitResult independent = dlfit::fit(data, with_threads(2, 1));
  double off = 0.0;
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    off = std::max(off, std::abs(independent.model.theta[k] - truth.theta[k]));
  EXPECT_GT(off, 1e-2) << parameter_table(truth, independent.model);
}

// The objective and the predicted variance by hand, for theta = estimate-like: exp(log(f/mean))
// makes alpha_i = (1 - floor) f_i / sum_j f_j + floor / N.
TEST(FitTest, ObjectiveAtTheStartIsTheDirectSum) {
  ReferenceData d;
  d.lights = 3;
  d.samples = 16;
  const double estimate[2][3] = {{2.0, 1.0, 5.0}, {0.5, 4.0, 1.0}};
  const double m1[2][3] = {{0.5, 0.0, 1.0}, {0.25, 0.75, 0.0}};
  const double m2[2][3] = {{1.0, 0.0, 2.0}, {0.5, 3.0, 0.0}};
  const bool contributes[2][3] = {{true, true, true}, {true, true, false}};
  for (int r = 0; r < 2; ++r) {
    d.points.push_back({1, r, 0});
    for (int i = 0; i < 3; ++i) {
      ReferenceEntry e;
      e.features.contributes = contributes[r][i];
      e.features.value.fill(1.0f);
      e.features.value[dl::kFeatureEstimate] = static_cast<float>(estimate[r][i]);
      e.m1 = m1[r][i];
      e.m2 = m2[r][i];
      d.entries.push_back(e);
    }
  }
  const AlphaModel start;  // estimate 1, floor 0.1
  for (int spp : {1, 2, 3, 4, 16, 1 << 24}) {
    SCOPED_TRACE("spp " + std::to_string(spp));
    // The choice's share of the variance: all of it up to 3 samples, then 3 / spp.
    const double s = spp <= 3 ? 1.0 : 3.0 / spp;
    EXPECT_DOUBLE_EQ(dlfit::choice_variance_share(spp), s);
    double want = 0.0, variance = 0.0;
    for (int r = 0; r < 2; ++r) {
      double total = 0.0, mean = 0.0;
      int n = 0;
      for (int i = 0; i < 3; ++i)
        if (contributes[r][i]) total += estimate[r][i], ++n;
      double second = 0.0;
      for (int i = 0; i < 3; ++i) {
        if (!contributes[r][i] || m2[r][i] == 0.0) continue;
        second += (m2[r][i] - (1.0 - s) * m1[r][i] * m1[r][i]) / (0.9 * estimate[r][i] / total + 0.1 / n);
        mean += m1[r][i];
      }
      want += second;
      variance += second - s * mean * mean;
    }
    const std::vector<ReferenceData> data = {d};
    // The library keeps g_ik in float: agreement to its rounding.
    const dlfit::Evaluation e = dlfit::evaluate(data, start, dlfit::Weighting::Absolute, spp);
    EXPECT_NEAR(e.objective, want, 1e-6 * want);
    EXPECT_NEAR(e.predicted_variance, variance / 2.0, 1e-6 * want);
    EXPECT_EQ(e.records, 2u);
    EXPECT_EQ(e.fitted_records, 2u);
    EXPECT_EQ(e.terms, 4u);

    const dlfit::FitResult r = dlfit::fit(data, with_threads(0, spp));
    EXPECT_DOUBLE_EQ(r.before.objective, e.objective);
    EXPECT_LE(r.after.objective, r.before.objective);
    // Uniform: alpha = 1/N.
    const double c = 1.0 - s;
    EXPECT_NEAR(r.objective_uniform,
                (1.0 - c * 0.25 + 2.0 - c * 1.0) * 3 + (0.5 - c * 0.0625 + 3.0 - c * 0.5625) * 2, 1e-12);
  }
}

TEST(FitTest, RecordsWithoutSecondMomentAreIgnored) {
  const AlphaModel truth = truth_model();
  Synthetic s;
  s.records = 300;
  auto data = synthetic(truth, s, 11);
  const dlfit::FitResult plain = dlfit::fit(data, with_threads(1));

  // The same records with dark ones in between: luminaires that contribute but gave m2 = 0.
  ReferenceData& d = data[0];
  ReferenceData mixed;
  mixed.lights = d.lights;
  mixed.samples = d.samples;
  std::mt19937_64 rng(3);
  for (std::size_t r = 0; r < d.size(); ++r) {
    for (int dark = 0; dark < 2; ++dark) {
      mixed.points.push_back({0, 0, 0});
      for (std::uint32_t i = 0; i < d.lights; ++i) {
        ReferenceEntry e;
        e.features = random_features(rng, s, false);
        mixed.entries.push_back(e);
      }
    }
    mixed.points.push_back(d.points[r]);
    for (const ReferenceEntry& e : d.record(r)) mixed.entries.push_back(e);
  }
  const std::vector<ReferenceData> both = {mixed};
  const dlfit::FitResult r = dlfit::fit(both, with_threads(1));
  EXPECT_EQ(r.before.records, 3 * d.size());
  EXPECT_EQ(r.before.fitted_records, d.size());
  EXPECT_EQ(r.before.terms, plain.before.terms);
  EXPECT_DOUBLE_EQ(r.before.objective, plain.before.objective);
  EXPECT_DOUBLE_EQ(r.after.objective, plain.after.objective);
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    EXPECT_DOUBLE_EQ(r.model.theta[k], plain.model.theta[k]) << dl::kParameterNames[k];
}

TEST(FitTest, ParametersWithoutDataStayPut) {
  AlphaModel truth = truth_model();
  truth.theta[dl::kParameterSun] = 0.0;
  Synthetic s;
  s.records = 500;
  s.sun_share = 0.0;
  s.missing_feature = dl::kFeatureSolidAngle;  // and no luminaire has a solid angle
  auto data = synthetic(truth, s, 5);
  dlfit::FitOptions options = with_threads(0);
  options.start.theta[dl::kParameterSun] = 3.0;
  options.start.theta[dl::kFeatureSolidAngle] = 0.25;
  const dlfit::FitResult r = dlfit::fit(data, options);
  EXPECT_TRUE(r.held[dl::kParameterSun]);
  EXPECT_TRUE(r.held[dl::kFeatureSolidAngle]);
  EXPECT_EQ(r.model.theta[dl::kParameterSun], 3.0);
  EXPECT_EQ(r.model.theta[dl::kFeatureSolidAngle], 0.25);
  // The others still fit.
  for (std::size_t k : {0, 1, 2, 3, 4, 7})
    EXPECT_NEAR(r.model.theta[k], truth.theta[k], 1e-4) << dl::kParameterNames[k];
  EXPECT_LT(r.after.objective, r.before.objective);
}

TEST(FitTest, OneLuminairePerRecordMovesNothing) {
  ReferenceData d;
  d.lights = 2;
  d.samples = 1;
  for (int r = 0; r < 10; ++r) {
    d.points.push_back({0, r, 0});
    ReferenceEntry lit;
    lit.features.contributes = true;
    lit.features.value.fill(1.0f + static_cast<float>(r));
    lit.m1 = 1.0;
    lit.m2 = 2.0;
    d.entries.push_back(lit);
    d.entries.push_back(ReferenceEntry{});  // cannot contribute
  }
  const std::vector<ReferenceData> data = {d};
  const dlfit::FitResult r = dlfit::fit(data, with_threads(0));
  for (std::size_t k = 0; k < dl::kParameterCount; ++k) {
    EXPECT_TRUE(r.held[k]) << dl::kParameterNames[k];
    EXPECT_EQ(r.model.theta[k], AlphaModel{}.theta[k]) << dl::kParameterNames[k];
  }
  EXPECT_DOUBLE_EQ(r.after.objective, 20.0);
  EXPECT_DOUBLE_EQ(r.before.predicted_variance, 1.0);
}

TEST(FitTest, RefusesDataWithNothingToFit) {
  const std::vector<ReferenceData> none;
  EXPECT_THROW(
      {
        try {
          dlfit::fit(none);
        } catch (const dl::Error& e) {
          EXPECT_STREQ(e.what(), "no records");
          throw;
        }
      },
      dl::Error);
  ReferenceData empty;
  empty.lights = 4;
  empty.samples = 1;
  EXPECT_THROW(dlfit::fit(std::vector<ReferenceData>{empty}), dl::Error);

  ReferenceData dark;
  dark.lights = 2;
  dark.samples = 1;
  for (int r = 0; r < 3; ++r) {
    dark.points.push_back({0, r, 0});
    for (int i = 0; i < 2; ++i) {
      ReferenceEntry e;
      e.features.contributes = true;
      e.features.value.fill(1.0f);
      dark.entries.push_back(e);
    }
  }
  try {
    dlfit::fit(std::vector<ReferenceData>{dark});
    ADD_FAILURE() << "no error";
  } catch (const dl::Error& e) {
    EXPECT_STREQ(e.what(), "nothing to fit: every luminaire's second moment is 0");
  }

  // Finite moments whose sum m2 / alpha overflows.
  ReferenceData huge = dark;
  for (ReferenceEntry& e : huge.entries) e.m2 = 1e308;
  try {
    dlfit::fit(std::vector<ReferenceData>{huge});
    ADD_FAILURE() << "no error";
  } catch (const dl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("objective at the start is inf"), std::string::npos)
        << e.what();
  }
}

// Files with different luminaire counts pool: the fit on both equals neither alone.
TEST(FitTest, PoolsFilesOfDifferentLightCounts) {
  const AlphaModel truth = truth_model();
  Synthetic a, b;
  a.records = b.records = 400;
  a.min_lights = 2, a.max_lights = 4;
  const auto small = synthetic(truth, a, 21, 4);
  const auto large = synthetic(truth, b, 22, 12);
  const std::vector<ReferenceData> data = {small[0], large[0]};
  const dlfit::FitResult r = dlfit::fit(data, with_threads(0));
  EXPECT_EQ(r.before.records, 800u);
  EXPECT_NEAR(r.before.objective, independent_objective(small, AlphaModel{}) + independent_objective(large, AlphaModel{}),
              1e-9 * r.before.objective);
  for (std::size_t k = 0; k < dl::kParameterCount; ++k)
    EXPECT_NEAR(r.model.theta[k], truth.theta[k], 1e-4) << parameter_table(truth, r.model);
}

}  // namespace

// dlfit's SIGINT/SIGTERM: a stop request ends the solve at the next iteration and the fit throws
// (no parameters are handed back, so none are written); without one the same fit runs on.
TEST(FitTest, StopRequestEndsTheFit) {
  const auto data = synthetic(truth_model(), Synthetic{}, 7);
  dlfit::FitOptions options = with_threads(2);
  int asked = 0;
  options.stop = [&] { return ++asked >= 2; };
  try {
    dlfit::fit(data, options);
    ADD_FAILURE() << "a stopped fit returned";
  } catch (const dl::Error& e) {
    EXPECT_STREQ(e.what(), "the fit was stopped");
  }
  // Stopped at the request: asked after the start point and the first step, then by fit() itself
  // (Ceres 2.1; never more than a step later).
  EXPECT_LE(asked, 4);
  options.stop = [] { return false; };
  EXPECT_GT(dlfit::fit(data, options).iterations, 2);
}
