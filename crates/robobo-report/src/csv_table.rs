//! [`csv_bytes`]: a table of row structs as CSV text, through the csv crate.

/// `rows` as CSV text, the header from the row type's field names (the csv crate's `serialize`): every
/// table with a fixed set of columns goes through here.
///
/// # Errors
/// The csv crate's error when a row cannot be serialised (e.g. a nested struct).
pub fn csv_bytes<T: serde::Serialize>(rows: &[T]) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    for row in rows {
        writer.serialize(row)?;
    }
    writer.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}
