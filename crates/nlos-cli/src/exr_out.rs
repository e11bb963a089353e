//! EXR float32 outputs (one layer per depth or image).
