//! PNG encoding of 8-bit images through the `png` crate.

use crate::error::{Error, Result};

/// Encode row-major 8-bit pixels (`channels` = 1 grey, 3 RGB, 4 RGBA) as PNG.
pub fn encode_png(data: &[u8], width: usize, height: usize, channels: usize) -> Result<Vec<u8>> {
    let color = match channels {
        1 => png::ColorType::Grayscale,
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        _ => {
            return Err(Error::invalid(
                "image",
                format!("must have 1, 3 or 4 channels, got {channels}"),
            ))
        }
    };
    if width == 0 || height == 0 || width > u32::MAX as usize || height > u32::MAX as usize {
        return Err(Error::invalid(
            "image",
            format!("size {width} x {height} cannot be encoded"),
        ));
    }
    if data.len() != width * height * channels {
        return Err(Error::invalid(
            "image",
            format!(
                "expected {width} x {height} x {channels} bytes, got {}",
                data.len()
            ),
        ));
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width as u32, height as u32);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc
            .write_header()
            .map_err(|e| Error::invalid("image", e.to_string()))?;
        wr.write_image_data(data)
            .map_err(|e| Error::invalid("image", e.to_string()))?;
        wr.finish()
            .map_err(|e| Error::invalid("image", e.to_string()))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_signature_and_size_check() {
        let b = encode_png(&[0u8; 12], 2, 2, 3).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n");
        assert!(encode_png(&[0u8; 11], 2, 2, 3).is_err());
    }
}
