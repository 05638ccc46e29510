"""Navigation observer of the reference law (not in the paper; agents/generalist/README.md,
round 26): the law reads a model-based estimate of its state instead of the raw sensor
where a noise gate says the sensor is noisy.

The estimate is predicted one step with the law's nominal model (:func:`rk4_step`) under
the torque actually applied, plus bias states, and corrected with the innovation
e = m − prediction as a critically damped second-order loop: state gain min(1, 2ω dt),
bias rate ω² e.  Position and attitude use ω_p (their biases: an NED velocity bias, which
enters the model as a current, and attitude-rate biases), the velocities ω_v (their
biases: acceleration biases).  A steady estimate is therefore unbiased under a constant
current or model error.

The noise gate reads σ̂, the noise level from the second difference of the measured
position, m_k − 2m_{k−1} + m_{k−2}, whose variance is 6σ² per axis under white noise of σ
and negligible under the vehicle's own motion: σ̂² is the T_n-filtered mean of
|Δ²m|²/18.  The law reads m + w (x̂ − m), w = clip(σ̂/s − 1, 0, 1), times the near-path
weight clip(2 − max(|y_f|, |z_f|)/b, 0, 1) of the 10 s filtered errors.
"""

from __future__ import annotations

import math

from numba import njit

from uuv_marl.control import layout as L
from uuv_marl.dynamics import rk4_step
from uuv_marl.frame import wrap


@njit(cache=True, inline="always")
def nav_observer(Pm, g, c, tau, dt, mx, my, mz, mth, mps, mu, mv, mw, mq, mr):
    """Advance the observer in ``c`` (controller state) with the measurement m and return
    the state the law reads (x, y, z, θ, ψ, u, v, w, q, r)."""
    o = L.C_OBS
    m = (mx, my, mz, mth, mps, mu, mv, mw, mq, mr)
    if c[L.C_OBS_ON] == 0.0:
        for k in range(10):
            c[o + k] = m[k]
        for k in range(L.C_OBS_C, L.C_OBS_ON):
            c[k] = 0.0
        c[L.C_OBS_ON] = 1.0
    else:
        wp = g[L.OBS_WP]
        wv = g[L.OBS_WV]
        s = (c[o], c[o + 1], c[o + 2], c[o + 3], c[o + 4], c[o + 5], c[o + 6], c[o + 7],
             c[o + 8], c[o + 9])  # fmt: skip
        cb = L.C_OBS_C
        p = rk4_step(Pm, s, tau[0], tau[1], tau[2], c[cb], c[cb + 1], c[cb + 2], dt)
        kp = min(1.0, 2.0 * wp * dt)
        kv = min(1.0, 2.0 * wv * dt)
        for k in range(10):
            pk = p[k]
            if k == 3 or k == 4:
                pk += dt * c[L.C_OBS_A + k - 3]
            elif k >= 5:
                pk += dt * c[L.C_OBS_B + k - 5]
            e = m[k] - pk
            if k == 4:
                e = wrap(e)
            if k < 5:
                c[o + k] = pk + kp * e
                if k < 3:
                    c[cb + k] += dt * wp * wp * e
                else:
                    c[L.C_OBS_A + k - 3] += dt * wp * wp * e
            else:
                c[o + k] = pk + kv * e
                c[L.C_OBS_B + k - 5] += dt * wv * wv * e
        c[o + 4] = wrap(c[o + 4])
    # noise gate
    w = 1.0
    slo = g[L.OBS_SLO]
    if slo > 0.0:
        m1 = L.C_OBS_M1
        if c[L.C_OBS_K] >= 2.0:
            d2 = 0.0
            for k in range(3):
                d = m[k] - 2.0 * c[m1 + k] + c[m1 + 3 + k]
                d2 += d * d
            c[L.C_OBS_V] += dt * (d2 / 18.0 - c[L.C_OBS_V]) / g[L.OBS_TN]
        else:
            c[L.C_OBS_K] += 1.0
        for k in range(3):
            c[m1 + 3 + k] = c[m1 + k]
            c[m1 + k] = m[k]
        w = min(1.0, max(0.0, math.sqrt(c[L.C_OBS_V]) / slo - 1.0))
    band = g[L.OBS_BAND]
    if band < math.inf:
        ef = max(abs(c[L.C_YF]), abs(c[L.C_ZF]))
        w *= min(1.0, max(0.0, 2.0 - ef / band))
    return (
        mx + w * (c[o] - mx), my + w * (c[o + 1] - my), mz + w * (c[o + 2] - mz),
        mth + w * (c[o + 3] - mth), mps + w * wrap(c[o + 4] - mps), mu + w * (c[o + 5] - mu),
        mv + w * (c[o + 6] - mv), mw + w * (c[o + 7] - mw), mq + w * (c[o + 8] - mq),
        mr + w * (c[o + 9] - mr),
    )  # fmt: skip
