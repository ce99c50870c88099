use crate::scene::EosKind;

/// Equation of state for the dynamic pressure (section 3.2.1).
#[derive(Debug, Clone, Copy)]
pub struct Eos {
    pub kind: EosKind,
    pub c2: f64,
    pub rho0: f64,
    pub gamma: f64,
    /// Density at which the linear form gives p = 0: (1 - chi) rho0, zero for eq 3.18.
    pub p_zero_density: f64,
}

impl Eos {
    #[inline(always)]
    pub fn pressure(&self, rho: f64) -> f64 {
        match self.kind {
            // eq 3.18 when p_zero_density = 0
            EosKind::Linear => self.c2 * (rho - self.p_zero_density),
            EosKind::Offset => self.c2 * (rho - self.rho0),
            // eq 3.17 with p0 = c^2 rho0 / gamma, so that dp/drho = c^2 at rho0
            EosKind::Tait => {
                self.c2 * self.rho0 / self.gamma * ((rho / self.rho0).powf(self.gamma) - 1.0)
            }
        }
    }
}
