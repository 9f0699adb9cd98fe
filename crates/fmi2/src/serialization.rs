//! Little-endian byte writer and reader for `fmi2SerializeFMUstate`/`fmi2DeSerializeFMUstate`.
//!
//! A serialized FMU state is: the magic bytes `marths-fmi2 FMU state`, the layer's format
//! version, the model identifier and GUID (both checked on reading), the layer's own state
//! (instance state, time, experiment), every parameter and input of the table in value-reference
//! order (through its reader), then whatever [`Model::serialize`](crate::Model::serialize) writes. Lengths are u64. The reader never panics: a short or foreign buffer is an `Err` with a
//! message saying what was expected where.

/// Writes values in the layer's byte format.
#[derive(Debug, Default)]
pub struct StateWriter {
    bytes: Vec<u8>,
}

impl StateWriter {
    pub(crate) fn new() -> StateWriter {
        StateWriter::default()
    }

    pub(crate) fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }

    pub(crate) fn write_raw(&mut self, bytes: &[u8]) {
        self.bytes.extend_from_slice(bytes);
    }

    /// One byte, 0 or 1.
    pub fn write_bool(&mut self, value: bool) {
        self.bytes.push(u8::from(value));
    }

    /// Four bytes.
    pub fn write_i32(&mut self, value: i32) {
        self.write_raw(&value.to_le_bytes());
    }

    /// Eight bytes.
    pub fn write_u64(&mut self, value: u64) {
        self.write_raw(&value.to_le_bytes());
    }

    /// Eight bytes (as u64).
    pub fn write_usize(&mut self, value: usize) {
        self.write_u64(value as u64);
    }

    /// Eight bytes, bit for bit (NaN payloads and -0.0 survive).
    pub fn write_f64(&mut self, value: f64) {
        self.write_raw(&value.to_le_bytes());
    }

    /// Length, then the bytes.
    pub fn write_bytes(&mut self, value: &[u8]) {
        self.write_usize(value.len());
        self.write_raw(value);
    }

    /// Length, then the UTF-8 bytes.
    pub fn write_str(&mut self, value: &str) {
        self.write_bytes(value.as_bytes());
    }

    /// Length, then the values.
    pub fn write_f64s(&mut self, values: &[f64]) {
        self.write_usize(values.len());
        for &value in values {
            self.write_f64(value);
        }
    }
}

/// Reads what a [`StateWriter`] wrote.
#[derive(Debug)]
pub struct StateReader<'a> {
    bytes: &'a [u8],
    position: usize,
}

impl<'a> StateReader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> StateReader<'a> {
        StateReader { bytes, position: 0 }
    }

    fn remaining(&self) -> usize {
        self.bytes.len() - self.position
    }

    pub(crate) fn read_raw(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        if n > self.remaining() {
            return Err(format!(
                "serialized FMU state is truncated: {what} needs {n} bytes at offset {}, but only {} are left",
                self.position,
                self.remaining()
            ));
        }
        let bytes = &self.bytes[self.position..self.position + n];
        self.position += n;
        Ok(bytes)
    }

    fn read_array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let mut array = [0; N];
        array.copy_from_slice(self.read_raw(N, what)?);
        Ok(array)
    }

    /// See [`StateWriter::write_bool`].
    pub fn read_bool(&mut self) -> Result<bool, String> {
        match self.read_array::<1>("a bool")? {
            [0] => Ok(false),
            [1] => Ok(true),
            [other] => Err(format!(
                "serialized FMU state is corrupt: byte {other} at offset {} is not a bool",
                self.position - 1
            )),
        }
    }

    /// See [`StateWriter::write_i32`].
    pub fn read_i32(&mut self) -> Result<i32, String> {
        self.read_array("an i32").map(i32::from_le_bytes)
    }

    /// See [`StateWriter::write_u64`].
    pub fn read_u64(&mut self) -> Result<u64, String> {
        self.read_array("a u64").map(u64::from_le_bytes)
    }

    /// See [`StateWriter::write_usize`].
    pub fn read_usize(&mut self) -> Result<usize, String> {
        let value = self.read_u64()?;
        usize::try_from(value)
            .map_err(|_| format!("serialized FMU state is corrupt: {value} does not fit a usize"))
    }

    /// See [`StateWriter::write_f64`].
    pub fn read_f64(&mut self) -> Result<f64, String> {
        self.read_array("an f64").map(f64::from_le_bytes)
    }

    /// A length that must be followed by `len * item_size` bytes.
    fn read_len(&mut self, item_size: usize, what: &str) -> Result<usize, String> {
        let len = self.read_usize()?;
        match len.checked_mul(item_size) {
            Some(size) if size <= self.remaining() => Ok(len),
            _ => Err(format!(
                "serialized FMU state is truncated or corrupt: {what} of length {len} at offset {} does not fit in the {} bytes left",
                self.position - 8,
                self.remaining()
            )),
        }
    }

    /// See [`StateWriter::write_bytes`].
    pub fn read_bytes(&mut self) -> Result<Vec<u8>, String> {
        let len = self.read_len(1, "a byte string")?;
        self.read_raw(len, "a byte string").map(<[u8]>::to_vec)
    }

    /// See [`StateWriter::write_str`].
    pub fn read_string(&mut self) -> Result<String, String> {
        let offset = self.position;
        String::from_utf8(self.read_bytes()?).map_err(|_| {
            format!("serialized FMU state is corrupt: the string at offset {offset} is not UTF-8")
        })
    }

    /// See [`StateWriter::write_f64s`].
    pub fn read_f64s(&mut self) -> Result<Vec<f64>, String> {
        let len = self.read_len(8, "an f64 vector")?;
        (0..len).map(|_| self.read_f64()).collect()
    }

    /// `Err` unless everything was read.
    pub(crate) fn finish(self) -> Result<(), String> {
        match self.remaining() {
            0 => Ok(()),
            n => Err(format!(
                "serialized FMU state has {n} bytes left over after the model's state: not written by this FMU build"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_bit_for_bit() {
        let mut w = StateWriter::new();
        w.write_bool(true);
        w.write_i32(-7);
        w.write_u64(u64::MAX);
        w.write_usize(42);
        w.write_f64(-0.0);
        w.write_f64(f64::from_bits(0x7ff8_0000_0000_0123));
        w.write_str("héllo");
        w.write_f64s(&[1.5, -2.25]);
        w.write_bytes(&[9, 8]);
        let bytes = w.into_bytes();
        let mut r = StateReader::new(&bytes);
        assert!(r.read_bool().unwrap());
        assert_eq!(r.read_i32().unwrap(), -7);
        assert_eq!(r.read_u64().unwrap(), u64::MAX);
        assert_eq!(r.read_usize().unwrap(), 42);
        assert_eq!(r.read_f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(r.read_f64().unwrap().to_bits(), 0x7ff8_0000_0000_0123);
        assert_eq!(r.read_string().unwrap(), "héllo");
        assert_eq!(r.read_f64s().unwrap(), vec![1.5, -2.25]);
        assert_eq!(r.read_bytes().unwrap(), vec![9, 8]);
        r.finish().unwrap();
    }

    #[test]
    fn truncated_and_corrupt_input_is_an_error() {
        let mut w = StateWriter::new();
        w.write_f64s(&[1.0, 2.0, 3.0]);
        let bytes = w.into_bytes();
        for cut in 0..bytes.len() {
            let err = StateReader::new(&bytes[..cut]).read_f64s().unwrap_err();
            assert!(err.contains("truncated"), "{err}");
        }
        // A huge length must not allocate or panic.
        let mut r = StateReader::new(&[0xff; 16]);
        assert!(r.read_f64s().unwrap_err().contains("does not fit"));
        assert!(
            StateReader::new(&[2])
                .read_bool()
                .unwrap_err()
                .contains("not a bool")
        );
        assert!(
            StateReader::new(&[1, 2])
                .finish()
                .unwrap_err()
                .contains("2 bytes left over")
        );
    }
}
