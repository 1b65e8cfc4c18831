//! `.npz` writing: a zip of `.npy` files, stored uncompressed. The `.npy` header (NumPy's format 1.0: a
//! magic string, a version, a little-endian length and a Python dict literal padded to 64 bytes) is ten
//! lines, written here rather than through a crate that would bring a second zip version.

use std::io::Write;

/// One float32 array: its name in the archive (without `.npy`), shape and values in C order.
pub(crate) struct Array<'a> {
    pub name: String,
    pub shape: Vec<usize>,
    pub values: &'a [f32],
}

/// The `.npy` bytes of `array`.
fn npy(array: &Array<'_>) -> Vec<u8> {
    let shape = match array.shape.as_slice() {
        [n] => format!("({n},)"),
        dims => format!(
            "({})",
            dims.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
        ),
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6) + version (2) + length (2) + header + newline, padded with spaces to a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + 4 * array.values.len());
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for value in array.values {
        bytes.extend_from_slice(&value.to_le_bytes());
    }
    bytes
}

/// The `.npz` archive of `arrays`.
pub(crate) fn npz(arrays: &[Array<'_>]) -> Result<Vec<u8>, zip::result::ZipError> {
    let mut writer = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for array in arrays {
        writer.start_file(format!("{}.npy", array.name), options)?;
        writer.write_all(&npy(array))?;
    }
    Ok(writer.finish()?.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_npy_header_is_numpys_format_one() {
        let bytes = npy(&Array {
            name: "w".into(),
            shape: vec![2, 3],
            values: &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        });
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        assert_eq!((10 + header_len) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert_eq!(
            header.trim_end(),
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"
        );
        assert_eq!(
            &bytes[10 + header_len..10 + header_len + 4],
            &1.0f32.to_le_bytes()
        );
        assert_eq!(bytes.len(), 10 + header_len + 24);
    }
}
