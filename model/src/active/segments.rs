//! The parameters of every segment, sampled from the maps along the cochlea at the cell
//! centres `x_i = (i + 1/2) dx`.

use super::params::ActiveParams;

/// Per-segment parameter values (SI units), index 0 at the base.
#[derive(Debug, Clone, PartialEq)]
pub struct Segments {
    /// Cell centre `x_i` in metres from the stapes.
    pub x_m: Vec<f64>,
    /// `m`, BM mass per area, kg/m².
    pub m: Vec<f64>,
    /// `k = m (2π f_GW(x - delta))²`, BM stiffness per area, Pa/m.
    pub k: Vec<f64>,
    /// `r`, BM resistance per area, Pa·s/m.
    pub r: Vec<f64>,
    /// `M`, OHC load mass, kg.
    pub ohc_m: Vec<f64>,
    /// `K`, OHC load stiffness, N/m.
    pub ohc_k: Vec<f64>,
    /// `R`, OHC load resistance, N·s/m.
    pub ohc_r: Vec<f64>,
    /// `G`, basolateral conductance, S.
    pub g_s: Vec<f64>,
    /// `C + Cg`, total membrane capacitance, F.
    pub c_total_f: Vec<f64>,
    /// `alpha_d`, A/m.
    pub alpha_d: Vec<f64>,
    /// `alpha_v`, A·s/m.
    pub alpha_v: Vec<f64>,
    /// `Imax`, A.
    pub imax_a: Vec<f64>,
    /// `g(x)`: 1, rolling off as a raised cosine to 0 over the apical `gain_taper_m`, times
    /// `gain_scale` and the hearing loss's factor at the place (`ohc_gain_knots`).
    pub gain: Vec<f64>,
    /// `w = w0 + w1 x / L`, BM width, m.
    pub width_m: Vec<f64>,
}

/// The OHC and MET maps sampled at shifted places `s`.
struct OhcMaps {
    ohc_m: Vec<f64>,
    ohc_k: Vec<f64>,
    ohc_r: Vec<f64>,
    g_s: Vec<f64>,
    c_total_f: Vec<f64>,
    alpha_d: Vec<f64>,
    alpha_v: Vec<f64>,
    imax_a: Vec<f64>,
}

impl OhcMaps {
    fn at(p: &ActiveParams, s: &[f64]) -> Self {
        let map = |lq: &super::params::LogQuadratic| -> Vec<f64> { s.iter().map(|&s| lq.at(s)).collect() };
        let c = map(&p.ohc_capacitance_f);
        let cg = map(&p.motor_capacitance_f);
        Self {
            ohc_m: map(&p.ohc_mass_kg),
            ohc_k: map(&p.ohc_stiffness_n_per_m),
            ohc_r: map(&p.ohc_resistance_n_s_per_m),
            g_s: map(&p.ohc_conductance_s),
            c_total_f: c.iter().zip(&cg).map(|(c, g)| c + g).collect(),
            alpha_d: map(&p.met_displacement_a_per_m),
            alpha_v: map(&p.met_velocity_a_s_per_m),
            imax_a: map(&p.met_saturation_a),
        }
    }
}

impl Segments {
    /// Samples every map of `p` at the cell centres. `p` must be valid.
    pub fn new(p: &ActiveParams) -> Self {
        let n = p.segments;
        let dx = p.dx_m();
        let x_m: Vec<f64> = (0..n).map(|i| (i as f64 + 0.5) * dx).collect();
        let s: Vec<f64> = x_m.iter().map(|x| (x - p.place_shift_m) / p.length_m).collect();
        let map = |lq: &super::params::LogQuadratic| -> Vec<f64> { s.iter().map(|&s| lq.at(s)).collect() };
        let m = map(&p.bm_mass_kg_per_m2);
        let k = x_m
            .iter()
            .zip(&m)
            .map(|(&x, &m)| {
                let w = 2.0 * std::f64::consts::PI * p.greenwood.frequency_hz(x - p.place_shift_m);
                m * w * w
            })
            .collect();
        let taper_start = p.length_m - p.gain_taper_m;
        let gain = x_m
            .iter()
            .map(|&x| {
                let g = if x <= taper_start || p.gain_taper_m == 0.0 {
                    1.0
                } else {
                    0.5 * (1.0 + (std::f64::consts::PI * (x - taper_start) / p.gain_taper_m).cos())
                };
                let loss =
                    if p.ohc_gain_knots.is_empty() { 1.0 } else { super::params::ohc_gain_at(&p.ohc_gain_knots, x) };
                g * p.gain_scale * loss
            })
            .collect();
        let mut out_maps = OhcMaps::at(p, &s);
        let (m, k, r) = match &p.fe_segments {
            Some(fe) => match &fe.active {
                // The calibrated rule (`fe_maps`): the BM's own mass, the resonance from the
                // shifted FE place map, the larger of the FE's and the default's damping
                // ratio, the default's OHC maps at the place of the same resonance.
                Some(cal) => {
                    let mut m = Vec::with_capacity(n);
                    let mut k = Vec::with_capacity(n);
                    let mut r = Vec::with_capacity(n);
                    let mut s_res = Vec::with_capacity(n);
                    for (seg, &x) in fe.segments.iter().zip(&x_m) {
                        let w = 2.0 * std::f64::consts::PI * super::fe_maps::resonance_hz(fe, cal, x);
                        let zeta_fe = seg.r_pa_s_per_m
                            / (2.0 * (seg.k_n_per_m3 * (seg.m_bm_kg_per_m2 + seg.m_nf_kg_per_m2)).sqrt());
                        let si = p.greenwood.place_m(w / (2.0 * std::f64::consts::PI)) / p.length_m;
                        let zeta = zeta_fe.max(super::fe_maps::damping_ratio(p, si));
                        m.push(seg.m_bm_kg_per_m2);
                        k.push(seg.m_bm_kg_per_m2 * w * w);
                        r.push(2.0 * zeta * seg.m_bm_kg_per_m2 * w);
                        s_res.push(si);
                    }
                    out_maps = OhcMaps::at(p, &s_res);
                    for (i, seg) in fe.segments.iter().enumerate() {
                        let psi = cal.met_sensitivity_scale * crate::fe::reduce::profile_at(&cal.profile, seg.cf_hz);
                        out_maps.alpha_d[i] *= psi;
                        out_maps.alpha_v[i] *= psi;
                        out_maps.imax_a[i] *= cal.met_saturation_scale;
                    }
                    (m, k, r)
                }
                // The bare reduction: the FE's partition with its near-field mass, the
                // default's OHC maps by place.
                None => (
                    fe.segments.iter().map(|s| s.m_bm_kg_per_m2 + s.m_nf_kg_per_m2).collect(),
                    fe.segments.iter().map(|s| s.k_n_per_m3).collect(),
                    fe.segments.iter().map(|s| s.r_pa_s_per_m).collect(),
                ),
            },
            None => (m, k, map(&p.bm_resistance_pa_s_per_m)),
        };
        let width_m = x_m.iter().map(|&x| p.bm_width_base_m + p.bm_width_increase_m * x / p.length_m).collect();
        Self {
            m,
            k,
            r,
            ohc_m: out_maps.ohc_m,
            ohc_k: out_maps.ohc_k,
            ohc_r: out_maps.ohc_r,
            g_s: out_maps.g_s,
            c_total_f: out_maps.c_total_f,
            alpha_d: out_maps.alpha_d,
            alpha_v: out_maps.alpha_v,
            imax_a: out_maps.imax_a,
            gain,
            width_m,
            x_m,
        }
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.x_m.len()
    }

    /// True if there are no segments.
    pub fn is_empty(&self) -> bool {
        self.x_m.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    /// The spec's checkpoints at x = 0.025 mm and 20.975 mm (four significant digits).
    #[test]
    fn maps_match_the_checkpoints() {
        let p = ActiveParams::default();
        let s = Segments::new(&p);
        let i = 0;
        assert!((s.x_m[i] - 0.025e-3).abs() < 1e-12);
        let tol = 6e-4;
        assert!(close(s.m[i], 1.201e-3, tol), "m = {}", s.m[i]);
        assert!(close(s.k[i], 3.609e7, tol), "k = {}", s.k[i]);
        assert!(close(s.r[i], 13.92, tol), "r = {}", s.r[i]);
        assert!(close(s.width_m[i], 1.003e-4, tol));
        assert!(close(s.ohc_m[i], 2.146e-11, tol));
        assert!(close(s.ohc_k[i], 0.2864, tol));
        assert!(close(s.g_s[i], 9.840e-8, tol));
        assert!(close(s.alpha_d[i], 1.769e-3, tol));
        assert!(close(s.alpha_v[i], 4.866e-6, tol));
        assert!(close(s.imax_a[i], 7.023e-10, tol));
        assert!(close(s.c_total_f[i], 1.276e-11 + 1.691e-11, tol));
        let j = 419;
        assert!((s.x_m[j] - 20.975e-3).abs() < 1e-12);
        assert!(close(s.m[j], 1.311e-2, tol), "m = {}", s.m[j]);
        assert!(close(s.k[j], 9.990e5, tol), "k = {}", s.k[j]);
        assert!(close(s.r[j], 34.30, tol));
        assert!(close(s.ohc_k[j], 8.843e-3, tol));
        let c_j = p.ohc_capacitance_f.at((s.x_m[j] - p.place_shift_m) / p.length_m);
        assert!(close(c_j, 3.426e-11, tol));
        // Gain taper: 1 basal of L - 3 mm, 0.5 half-way, near 0 at the apex.
        assert_eq!(s.gain[0], 1.0);
        assert_eq!(s.gain[579], 1.0);
        assert!(s.gain[640..].windows(2).all(|w| w[1] < w[0]));
        assert!((s.gain[669] - 0.5).abs() < 0.02 && (s.gain[670] - 0.5).abs() < 0.02);
        assert!(s.gain[699] < 1e-3);
    }
}
