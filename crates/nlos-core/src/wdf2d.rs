//! WDF of 2D fields: the full 4D WDF of small fields, slices W(x, ν_x) at fixed (y, ν_y), the ν_y-integrated slice, and the general linear WDF-domain kernel K of paper Eqs. 3–4.
