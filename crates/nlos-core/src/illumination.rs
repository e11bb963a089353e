//! Confocal and non-confocal illumination of the target plane and the captured field (paper Eqs. 18–19).
