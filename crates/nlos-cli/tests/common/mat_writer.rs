//! A minimal MAT v5 writer for the tests (cases scipy does not produce, and captures in the
//! layouts other labs ship).

/// A minimal MAT v5 writer for cases scipy does not produce: doubles stored as small ints,
/// small-element data, big-endian files.
pub struct MatWriter {
    pub big: bool,
    pub out: Vec<u8>,
}

impl MatWriter {
    pub fn new(big: bool) -> Self {
        let mut out = b"MATLAB 5.0 MAT-file, written by the nlos tests".to_vec();
        out.resize(116, b' ');
        out.extend_from_slice(&[0; 8]);
        if big {
            out.extend_from_slice(&[0x01, 0x00]);
            out.extend_from_slice(b"MI");
        } else {
            out.extend_from_slice(&[0x00, 0x01]);
            out.extend_from_slice(b"IM");
        }
        Self { big, out }
    }

    pub fn u32(&self, v: u32) -> [u8; 4] {
        if self.big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    }

    /// One element (small format when it fits in 4 bytes and `small`).
    pub fn element(&self, ty: u32, payload: &[u8], small: bool) -> Vec<u8> {
        let mut e = Vec::new();
        if small && payload.len() <= 4 {
            e.extend_from_slice(&self.u32(((payload.len() as u32) << 16) | ty));
            let mut p = payload.to_vec();
            p.resize(4, 0);
            e.extend_from_slice(&p);
        } else {
            e.extend_from_slice(&self.u32(ty));
            e.extend_from_slice(&self.u32(payload.len() as u32));
            e.extend_from_slice(payload);
            e.resize(e.len().div_ceil(8) * 8, 0);
        }
        e
    }

    /// A double-class matrix whose values are stored with miType `ty` from `raw` bytes.
    pub fn matrix(&mut self, name: &str, dims: &[i32], ty: u32, raw: &[u8], small: bool) {
        let mut body = Vec::new();
        let mut flags = self.u32(6).to_vec();
        flags.extend_from_slice(&[0; 4]);
        body.extend(self.element(6, &flags, false));
        let d: Vec<u8> = dims.iter().flat_map(|&v| self.u32(v as u32)).collect();
        body.extend(self.element(5, &d, false));
        body.extend(self.element(1, name.as_bytes(), true));
        body.extend(self.element(ty, raw, small));
        let el = self.element(14, &body, false);
        self.out.extend(el);
    }

    /// A double matrix of `values` (MATLAB's column-major order), stored as miDOUBLE.
    pub fn double(&mut self, name: &str, dims: &[usize], values: &[f64]) {
        let raw: Vec<u8> = values
            .iter()
            .flat_map(|v| {
                if self.big {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                }
            })
            .collect();
        let d: Vec<i32> = dims.iter().map(|&v| v as i32).collect();
        self.matrix(name, &d, 9, &raw, false);
    }

    /// Writes the file.
    pub fn write(&self, path: &std::path::Path) {
        std::fs::write(path, &self.out).unwrap();
    }
}
