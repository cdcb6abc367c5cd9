//! # mm-gn: magnetic field sequence matching by Gauss-Newton
//!
//! Lays the last few metres of measured field `[m_h, m_v]`, placed along the INS track,
//! onto a [`mag_map::MagMap`] by the rigid transform `xi = [p_x0, p_y0, dphi]` that fits
//! best (the paper's eqs. 16-24).
