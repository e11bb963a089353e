//! Fresnel focusing error (paper Eq. 20) and the WDF error maps of paper Fig. 4.
