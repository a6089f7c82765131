//! Body of the `exr` fuzz target, shared with the corpus replay test: the reference-image
//! reader on arbitrary bytes. Properties: no panic, no allocation beyond the documented
//! pixel limit; an error says what is wrong; an image that reads has `width × height` pixels.

use bdpm_host::image_io::{MAX_EXR_PIXELS, read_exr_bytes};

pub fn check(data: &[u8]) {
    match read_exr_bytes(data) {
        Ok(img) => {
            assert_eq!(img.pixels.len(), img.width as usize * img.height as usize);
            assert!(img.pixels.len() <= MAX_EXR_PIXELS);
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}
