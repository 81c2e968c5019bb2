"""Would the exact modal step serve interaction? A measurement (plain Python, no packages):
    python3 sweeps/bench/staggered-exact.py

A structure mode (unit modal mass, w_b, shape value phi under the wheel) coupled to a
vehicle mass m on a contact spring k, at rest on the structure and set swinging. The exact
recurrence needs the load over the step in advance, so an exact-integrator variant for
interaction must predict the contact force at the step's end (here linearly from the last
two steps) and advance the mode and the vehicle each exactly for that load: an explicit,
staggered coupling. Against the closed-form solution of the 2-DOF system, it is compared
with Newmark's average acceleration on the coupled system (implicit, what the engine
does), at steps of P points a period of the highest coupled frequency.
"""
import math

W_B, PHI, K, M = 2 * math.pi * 5.0, 0.05, 1.0e5, 2.0
T_END = 2.0


def modes():
    """Closed form of M x'' + K x = 0, M = diag(1, m), K = [[w_b^2 + k phi^2, -k phi], [-k phi, k]]."""
    a, b, d = W_B**2 + K * PHI**2, -K * PHI, K
    # Symmetric form S = M^-1/2 K M^-1/2.
    s11, s12, s22 = a, b / math.sqrt(M), d / M
    tr, det = s11 + s22, s11 * s22 - s12 * s12
    l1 = tr / 2 - math.sqrt(tr * tr / 4 - det)
    l2 = tr / 2 + math.sqrt(tr * tr / 4 - det)
    vecs = []
    for lam in (l1, l2):
        v = (s12, lam - s11)
        n = math.hypot(*v)
        vecs.append((v[0] / n, v[1] / n))
    return (math.sqrt(l1), math.sqrt(l2)), vecs


def exact(t, x0):
    """x(t) from rest at x0 (q, y)."""
    (w1, w2), vecs = modes()
    z0 = (x0[0], x0[1] * math.sqrt(M))
    out = [0.0, 0.0]
    for w, v in ((w1, vecs[0]), (w2, vecs[1])):
        c = v[0] * z0[0] + v[1] * z0[1]
        out[0] += c * v[0] * math.cos(w * t)
        out[1] += c * v[1] * math.cos(w * t)
    return out[0], out[1] / math.sqrt(M)


def recurrence(w, dt):
    """Undamped Nigam-Jennings coefficients (unit mass)."""
    s, c = math.sin(w * dt), math.cos(w * dt)
    k = w * w
    return (c, s / w, (s / (w * dt) - c) / k, (1 - s / (w * dt)) / k,
            -w * s, c, (-1 / dt + s * w + c / dt) / k, (1 - c) / (k * dt))


def staggered(dt, x0):
    a, b, c, d, av, bv, cv, dv = recurrence(W_B, dt)
    q, qd, y, yd = x0[0], 0.0, x0[1], 0.0
    f_old = f = K * (y - PHI * q)
    worst, steps = 0.0, int(T_END / dt)
    for n in range(1, steps + 1):
        f_end = 2 * f - f_old
        p0, p1 = PHI * f, PHI * f_end
        q, qd = a * q + b * qd + c * p0 + d * p1, av * q + bv * qd + cv * p0 + dv * p1
        a0, a1 = -f / M, -f_end / M
        y, yd = y + yd * dt + dt * dt * (2 * a0 + a1) / 6, yd + dt * (a0 + a1) / 2
        f_old, f = f, K * (y - PHI * q)
        if not math.isfinite(y) or abs(y) > 1e3:
            return math.inf
        worst = max(worst, abs(y - exact(n * dt, x0)[1]))
    return worst


def newmark(dt, x0):
    """Average acceleration on the coupled 2-DOF system."""
    a0, a2, a3 = 4 / dt**2, 4 / dt, 1.0
    kk = ((W_B**2 + K * PHI**2, -K * PHI), (-K * PHI, K))
    mm = (1.0, M)
    x, v = list(x0), [0.0, 0.0]
    acc = [-(kk[i][0] * x[0] + kk[i][1] * x[1]) / mm[i] for i in range(2)]
    e = [[kk[i][j] + (a0 * mm[i] if i == j else 0.0) for j in range(2)] for i in range(2)]
    det = e[0][0] * e[1][1] - e[0][1] * e[1][0]
    worst, steps = 0.0, int(T_END / dt)
    for n in range(1, steps + 1):
        r = [mm[i] * (a0 * x[i] + a2 * v[i] + a3 * acc[i]) for i in range(2)]
        x1 = [(r[0] * e[1][1] - e[0][1] * r[1]) / det, (e[0][0] * r[1] - e[1][0] * r[0]) / det]
        acc1 = [a0 * (x1[i] - x[i]) - a2 * v[i] - a3 * acc[i] for i in range(2)]
        v = [v[i] + dt * (acc[i] + acc1[i]) / 2 for i in range(2)]
        x, acc = x1, acc1
        worst = max(worst, abs(x[1] - exact(n * dt, x0)[1]))
    return worst


if __name__ == "__main__":
    (w1, w2), _ = modes()
    x0 = (0.0, 1e-3)
    print(f"coupled frequencies {w1 / 2 / math.pi:.2f} and {w2 / 2 / math.pi:.2f} Hz; "
          f"vehicle displaced 1 mm, {T_END} s; the largest error in its displacement, "
          "÷ 1 mm:")
    print(f"{'points/period':>14} {'staggered exact':>16} {'Newmark':>10}")
    for p in (200, 100, 50, 20, 10, 5, 3):
        dt = 2 * math.pi / w2 / p
        s, n = staggered(dt, x0), newmark(dt, x0)
        print(f"{p:>14} {('unstable' if s == math.inf else f'{s / 1e-3:.2e}'):>16} {n / 1e-3:>10.2e}")
