#include <directlight/bsdf.h>

#include "sampling_math.h"

#include <algorithm>
#include <cmath>

namespace dl {

using detail::kPi;

namespace {

glm::vec3 diffuse(const Material& m) { return m.albedo * (1.0f / kPi); }

glm::vec3 mirror(const glm::vec3& n, const glm::vec3& wo) { return 2.0f * glm::dot(wo, n) * n - wo; }

// The cosine-weighted hemisphere about n (Malley's method: a uniform disc point lifted).
glm::vec3 sample_cosine(const glm::vec3& n, glm::vec2 u) {
  return detail::about_axis(n, std::sqrt(u.x), std::sqrt(std::max(0.0f, 1.0f - u.x)), u.y);
}

float pdf_cosine(const glm::vec3& n, const glm::vec3& wi) {
  return std::max(0.0f, glm::dot(n, wi)) * (1.0f / kPi);
}

// The lobe cos^m about `axis`: cos = u^(1/(m+1)), pdf (m + 1) / (2 pi) cos^m.
glm::vec3 sample_lobe(const glm::vec3& axis, float m, glm::vec2 u) {
  const float cos_t = std::pow(u.x, 1.0f / (m + 1.0f));
  const float sin_t = std::sqrt(std::max(0.0f, 1.0f - cos_t * cos_t));
  return detail::about_axis(axis, sin_t, cos_t, u.y);
}

float pdf_lobe(const glm::vec3& axis, float m, const glm::vec3& wi) {
  const float c = glm::dot(axis, wi);
  return c > 0.0f ? (m + 1.0f) / (2.0f * kPi) * std::pow(c, m) : 0.0f;
}

}  // namespace

BsdfSample Bsdf::sample(const glm::vec3& n, const glm::vec3& wo, glm::vec2 u) const {
  BsdfSample s;
  s.wi = sample_cosine(n, u);
  s.pdf = pdf_cosine(n, s.wi);
  if (s.pdf > 0.0f) s.f = eval(n, s.wi, wo);
  return s;
}

float Bsdf::pdf(const glm::vec3& n, const glm::vec3& wi, const glm::vec3& /*wo*/) const {
  return pdf_cosine(n, wi);
}

PhongBsdf::PhongBsdf(const Material& m) : m_(&m) {
  const float d = detail::luminance(m.albedo), s = detail::luminance(m.specular);
  specular_share_ = s > 0.0f ? s / (d + s) : 0.0f;
  ReflectionBound& b = bound_.emplace();
  b.diffuse = d / kPi;
  if (m.specular != glm::vec3(0.0f)) {
    b.exponent = m.exponent;
    b.specular = s * (m.exponent + 2.0f) / (2.0f * kPi);
  } else {
    constant_ = diffuse(m);
  }
}

glm::vec3 PhongBsdf::eval(const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) const {
  glm::vec3 f = diffuse(*m_);
  if (m_->specular != glm::vec3(0.0f)) {
    const float c = glm::dot(mirror(n, wo), wi);
    if (c > 0.0f)
      f += m_->specular * ((m_->exponent + 2.0f) / (2.0f * kPi) *
                           (m_->exponent == 0.0f ? 1.0f : std::pow(c, m_->exponent)));
  }
  return f;
}

BsdfSample PhongBsdf::sample(const glm::vec3& n, const glm::vec3& wo, glm::vec2 u) const {
  BsdfSample s;
  // One number picks the lobe and, stretched back to [0, 1), draws within it.
  if (u.x < specular_share_) {
    u.x = std::min(u.x / specular_share_, 0x1.fffffep-1f);
    s.wi = sample_lobe(mirror(n, wo), m_->exponent, u);
  } else {
    u.x = std::min((u.x - specular_share_) / (1.0f - specular_share_), 0x1.fffffep-1f);
    s.wi = sample_cosine(n, u);
  }
  s.pdf = pdf(n, s.wi, wo);
  // Below the surface the direction carries nothing (the estimator's cosine is 0).
  if (s.pdf > 0.0f && glm::dot(n, s.wi) > 0.0f) s.f = eval(n, s.wi, wo);
  return s;
}

float PhongBsdf::pdf(const glm::vec3& n, const glm::vec3& wi, const glm::vec3& wo) const {
  float p = (1.0f - specular_share_) * pdf_cosine(n, wi);
  if (specular_share_ > 0.0f) p += specular_share_ * pdf_lobe(mirror(n, wo), m_->exponent, wi);
  return p;
}

std::optional<ReflectionBound> PhongBsdf::bound() const { return bound_; }

}  // namespace dl
