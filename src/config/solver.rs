//! Solver settings: the coupling method, the Newmark constants, the time window.

use crate::model::vehicle::ContactLaw;

/// Newmark parameters and the derived constants a0…a5 for one time step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Newmark {
    pub gamma: f64,
    pub beta: f64,
    pub dt: f64,
    pub a0: f64,
    pub a1: f64,
    pub a2: f64,
    pub a3: f64,
    pub a4: f64,
    pub a5: f64,
}

impl Newmark {
    /// Average acceleration (γ = 1/2, β = 1/4), the paper's choice.
    pub fn average_acceleration(dt: f64) -> Newmark {
        Newmark::new(0.5, 0.25, dt)
    }

    pub fn new(gamma: f64, beta: f64, dt: f64) -> Newmark {
        Newmark {
            gamma,
            beta,
            dt,
            a0: 1.0 / (beta * dt * dt),
            a1: gamma / (beta * dt),
            a2: 1.0 / (beta * dt),
            a3: 1.0 / (2.0 * beta) - 1.0,
            a4: gamma / beta - 1.0,
            a5: 0.5 * dt * (gamma / beta - 2.0),
        }
    }

    /// The history part of the effective load for one DOF: a0 x0 + a2 ẋ0 + a3 ẍ0.
    #[inline(always)]
    pub fn inertia_history(&self, x: f64, v: f64, a: f64) -> f64 {
        self.a0 * x + self.a2 * v + self.a3 * a
    }

    /// The history part of the velocity: ẋ1 = a1 x1 − (a1 x0 + a4 ẋ0 + a5 ẍ0).
    #[inline(always)]
    pub fn velocity_history(&self, x: f64, v: f64, a: f64) -> f64 {
        self.a1 * x + self.a4 * v + self.a5 * a
    }

    /// Advances (x0, ẋ0, ẍ0) to t1 given x1: returns (ẋ1, ẍ1). `T`: f64, or a vector of
    /// lanes (the lockstep engine), each lane the same operations in the same order.
    #[inline(always)]
    pub fn update<T>(&self, x0: T, v0: T, a0: T, x1: T) -> (T, T)
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T>,
        f64: std::ops::Mul<T, Output = T>,
    {
        let acc = self.a0 * (x1 - x0) - self.a2 * v0 - self.a3 * a0;
        let vel = v0 + self.dt * ((1.0 - self.gamma) * a0 + self.gamma * acc);
        (vel, acc)
    }
}

/// How structure and car are coupled inside a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The paper's fixed-point iteration (Yang & Fonder) with relaxation.
    Iterative,
    /// The exact solve of the coupled step (Schur complement over the contacts).
    Coupled,
}

/// How the modes are advanced in time under prescribed loads (trains of axle loads).
/// Interaction (a vehicle with DOFs on its contact springs) always takes Newmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Newmark's average acceleration (or `[solver] newmark`'s γ, β).
    Newmark,
    /// Each mode's exact step for a load linear between samples (Nigam–Jennings,
    /// `stepper::recurrence`), the load read from the train's position-domain table.
    Exact,
}

impl Integrator {
    pub fn as_str(self) -> &'static str {
        match self {
            Integrator::Newmark => "newmark",
            Integrator::Exact => "exact",
        }
    }
}

/// Solver settings shared by every scenario of a run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverSettings {
    pub method: Method,
    pub contact: ContactLaw,
    pub newmark: Newmark,
    /// The time integration of trains of axle loads (`newmark.dt` is the step of both).
    pub integrator: Integrator,
    /// ε of the convergence test ‖q′ − q⁽ᵏ⁾‖ ≤ ε (‖q′ − q₀‖ + floor).
    pub tolerance: f64,
    /// floor = tolerance_floor · ‖q′‖: keeps the test meaningful when the structure barely
    /// moves within a step (relative, so it needs no units).
    pub tolerance_floor: f64,
    /// Relaxation η ∈ (0, 1].
    pub relaxation: f64,
    pub max_iterations: u32,
}

impl SolverSettings {
    /// The paper's settings: iterative, average acceleration, ε = 1e-8, η = 1.
    pub fn paper(dt: f64) -> SolverSettings {
        SolverSettings {
            method: Method::Iterative,
            contact: ContactLaw::Bilateral,
            newmark: Newmark::average_acceleration(dt),
            integrator: Integrator::Newmark,
            tolerance: 1e-8,
            tolerance_floor: 1e-6,
            relaxation: 1.0,
            max_iterations: 100,
        }
    }
}

/// Where the time window ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WindowEnd {
    /// The last axle leaves x = L (default).
    RearLeaves,
    /// The front axle reaches x = L (the paper's stage 1 to stage 3).
    FrontAtEnd,
}
