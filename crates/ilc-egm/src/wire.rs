//! The cycle's decoder: reads a controller datagram into a fixed-size [`RobotView`] without
//! allocating, so the receive → decide → send path allocates nothing per cycle.
//!
//! prost's generated `EgmRobot` (used everywhere else) keeps repeated fields in `Vec`s, so
//! decoding one allocates. This reader walks the protobuf wire format (varint, 64-bit,
//! length-delimited, 32-bit fields) and keeps only what the adapter uses; everything else is
//! skipped as protobuf requires. Repeated fields accept packed and unpacked encodings and
//! sub-messages seen twice are merged, exactly like prost (`tests/wire.rs` checks the two agree).

use crate::codec::{DecodeError, MAX_DATAGRAM};

/// Most axes a joint list may carry (6 robot joints + 6 external axes, with room).
pub const MAX_AXES: usize = 16;

/// Up to [`MAX_AXES`] values, inline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes {
    len: usize,
    values: [f64; MAX_AXES],
}

impl Default for Axes {
    fn default() -> Self {
        Self {
            len: 0,
            values: [0.0; MAX_AXES],
        }
    }
}

impl Axes {
    /// The values.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }

    fn push(&mut self, v: f64) -> Result<(), &'static str> {
        if self.len == MAX_AXES {
            return Err("more than 16 values in a repeated field");
        }
        self.values[self.len] = v;
        self.len += 1;
        Ok(())
    }
}

/// The measured force, as it lies on the wire (its layout depends on the RobotWare version).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceField {
    /// Field 1 as doubles (RobotWare 6's `force`), if present.
    pub field1_doubles: Option<Axes>,
    /// Field 1 as a bool (RobotWare 7's `fcActive`), if present.
    pub fc_active: Option<bool>,
    /// Field 2 as doubles (RobotWare 7's `force`), if present.
    pub field2_doubles: Option<Axes>,
    /// Some field had a wire type neither layout allows.
    pub unreadable: bool,
}

/// What the adapter reads from one `EgmRobot` datagram. Units as on the wire (degrees, mm).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotView {
    /// Header sequence number.
    pub seqno: Option<u32>,
    /// Header time stamp, ms.
    pub tm: Option<u32>,
    /// Header message type (2 = DATA).
    pub mtype: Option<i32>,
    /// `feedBack` was present.
    pub has_feedback: bool,
    /// Feedback joints.
    pub joints: Option<Axes>,
    /// Feedback Cartesian position, mm.
    pub pos: Option<[f64; 3]>,
    /// Feedback orientation quaternion (u0..u3).
    pub orient: Option<[f64; 4]>,
    /// Feedback clock `EgmClock` (sec, usec).
    pub clock: Option<(u64, u64)>,
    /// Feedback PTP time stamp `EgmTimestamp` (sec, nsec): RobotWare 7 only.
    pub timestamp: Option<(u64, u64)>,
    /// Planned joints (the reference in use).
    pub planned_joints: Option<Axes>,
    /// Planned Cartesian position, mm.
    pub planned_pos: Option<[f64; 3]>,
    /// Motor state (1 on, 2 off).
    pub motor_state: Option<i32>,
    /// Motion control state (1 error, 2 stopped, 3 running).
    pub mci_state: Option<i32>,
    /// RAPID execution state (1 stopped, 2 running).
    pub rapid_state: Option<i32>,
    /// The measured force, undecided layout.
    pub force: Option<ForceField>,
    /// Controller utilisation, %.
    pub utilization: Option<f64>,
    /// Move index: RobotWare 7 only.
    pub move_index: Option<u32>,
    /// Fields 12–14 (collision info, RAPID data, torque references): RobotWare 7 only.
    pub rw7_extras: bool,
}

#[derive(Clone, Copy)]
enum Value<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    Fixed32,
}

/// Reads the fields of one message; `None` at its end.
struct Fields<'a> {
    buf: &'a [u8],
}

fn varint(buf: &mut &[u8]) -> Result<u64, &'static str> {
    let mut v: u64 = 0;
    for i in 0..10 {
        let (&b, rest) = buf.split_first().ok_or("truncated varint")?;
        *buf = rest;
        v |= u64::from(b & 0x7f) << (7 * i);
        if b < 0x80 {
            return Ok(v);
        }
    }
    Err("varint longer than 10 bytes")
}

fn take<'a>(buf: &mut &'a [u8], n: usize) -> Result<&'a [u8], &'static str> {
    if buf.len() < n {
        return Err("truncated field");
    }
    let (head, rest) = buf.split_at(n);
    *buf = rest;
    Ok(head)
}

impl<'a> Iterator for Fields<'a> {
    type Item = Result<(u32, Value<'a>), &'static str>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.buf.is_empty() {
            return None;
        }
        Some(self.field())
    }
}

impl<'a> Fields<'a> {
    fn field(&mut self) -> Result<(u32, Value<'a>), &'static str> {
        let key = varint(&mut self.buf)?;
        let number = key >> 3;
        if number == 0 || number > u64::from(u32::MAX >> 3) {
            return Err("invalid field number");
        }
        let value = match key & 7 {
            0 => Value::Varint(varint(&mut self.buf)?),
            1 => Value::Fixed64(u64::from_le_bytes(take(&mut self.buf, 8)?.try_into().unwrap_or([0; 8]))),
            2 => {
                let len = usize::try_from(varint(&mut self.buf)?).map_err(|_| "length too large")?;
                Value::Bytes(take(&mut self.buf, len)?)
            }
            5 => {
                take(&mut self.buf, 4)?;
                Value::Fixed32
            }
            _ => return Err("unsupported wire type (groups are not EGM)"),
        };
        Ok((number as u32, value))
    }
}

fn fields(buf: &[u8]) -> Fields<'_> {
    Fields { buf }
}

const WRONG_TYPE: &str = "a field has the wrong wire type";

fn double(v: Value) -> Result<f64, &'static str> {
    match v {
        Value::Fixed64(bits) => Ok(f64::from_bits(bits)),
        _ => Err(WRONG_TYPE),
    }
}

fn uint(v: Value) -> Result<u64, &'static str> {
    match v {
        Value::Varint(x) => Ok(x),
        _ => Err(WRONG_TYPE),
    }
}

fn sub<'a>(v: Value<'a>) -> Result<&'a [u8], &'static str> {
    match v {
        Value::Bytes(b) => Ok(b),
        _ => Err(WRONG_TYPE),
    }
}

/// Each double of one occurrence of a repeated double field, packed or not.
fn each_double(v: Value, mut f: impl FnMut(f64) -> Result<(), &'static str>) -> Result<(), &'static str> {
    match v {
        Value::Fixed64(bits) => f(f64::from_bits(bits)),
        Value::Bytes(b) if b.len() % 8 == 0 => b
            .chunks_exact(8)
            .try_for_each(|c| f(f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))),
        _ => Err(WRONG_TYPE),
    }
}

/// Appends a repeated double, packed or not.
fn repeated_double(into: &mut Axes, v: Value) -> Result<(), &'static str> {
    each_double(v, |x| into.push(x))
}

fn joints(into: &mut Option<Axes>, msg: &[u8]) -> Result<(), &'static str> {
    let axes = into.get_or_insert_with(Axes::default);
    for f in fields(msg) {
        if let (1, v) = f? {
            repeated_double(axes, v)?;
        }
    }
    Ok(())
}

/// A message of `K` double fields numbered 1..=K (`EgmCartesian`, `EgmQuaternion`).
fn doubles<const K: usize>(into: &mut Option<[f64; K]>, msg: &[u8]) -> Result<(), &'static str> {
    let p = into.get_or_insert([0.0; K]);
    for f in fields(msg) {
        if let (n, v) = f?
            && (1..=K).contains(&(n as usize))
        {
            p[n as usize - 1] = double(v)?;
        }
    }
    Ok(())
}

fn pair(into: &mut Option<(u64, u64)>, msg: &[u8]) -> Result<(), &'static str> {
    let p = into.get_or_insert((0, 0));
    for f in fields(msg) {
        match f? {
            (1, v) => p.0 = uint(v)?,
            (2, v) => p.1 = uint(v)?,
            _ => {}
        }
    }
    Ok(())
}

/// `EgmPose`: position and orientation (Euler angles skipped).
fn pose(pos: &mut Option<[f64; 3]>, orient: Option<&mut Option<[f64; 4]>>, msg: &[u8]) -> Result<(), &'static str> {
    let mut orient = orient;
    for f in fields(msg) {
        match f? {
            (1, v) => doubles(pos, sub(v)?)?,
            (2, v) => {
                let b = sub(v)?;
                if let Some(o) = orient.as_deref_mut() {
                    doubles(o, b)?;
                }
            }
            (3, v) => {
                sub(v)?;
            }
            _ => {}
        }
    }
    Ok(())
}

/// A single enum-state sub-message (`state = 1`).
fn state(into: &mut Option<i32>, msg: &[u8]) -> Result<(), &'static str> {
    let s = into.get_or_insert(0);
    for f in fields(msg) {
        if let (1, v) = f? {
            *s = uint(v)? as i32;
        }
    }
    Ok(())
}

fn force(into: &mut Option<ForceField>, msg: &[u8]) {
    let f = into.get_or_insert_with(ForceField::default);
    let mut read = || -> Result<(), &'static str> {
        for field in fields(msg) {
            match field? {
                (1, v @ (Value::Fixed64(_) | Value::Bytes(_))) => {
                    repeated_double(f.field1_doubles.get_or_insert_with(Axes::default), v)?
                }
                (1, Value::Varint(b)) => f.fc_active = Some(b != 0),
                (2, v) => repeated_double(f.field2_doubles.get_or_insert_with(Axes::default), v)?,
                (1, _) => return Err(WRONG_TYPE),
                _ => {}
            }
        }
        Ok(())
    };
    if read().is_err() {
        f.unreadable = true;
    }
}

impl RobotView {
    /// Reads a controller datagram: bounded, well-formed protobuf, a header with a sequence
    /// number and message type DATA (the checks of [`crate::codec::decode_robot`]).
    pub fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        match bytes.len() {
            0 => return Err(DecodeError::Empty),
            len if len > MAX_DATAGRAM => return Err(DecodeError::Oversized { len, max: MAX_DATAGRAM }),
            _ => {}
        }
        let mut v = Self::default();
        v.read(bytes).map_err(|reason| DecodeError::Malformed {
            message: "EgmRobot",
            reason: reason.into(),
        })?;
        let invalid = |reason: &'static str| DecodeError::Invalid {
            message: "EgmRobot",
            reason: reason.into(),
        };
        match (v.seqno, v.mtype) {
            (_, None) if v.seqno.is_none() => Err(invalid("no header or no sequence number")),
            (None, _) => Err(invalid("header without a sequence number")),
            (_, Some(2)) => Ok(v),
            _ => Err(invalid("message type is not DATA")),
        }
    }

    fn read(&mut self, bytes: &[u8]) -> Result<(), &'static str> {
        for f in fields(bytes) {
            match f? {
                (1, v) => self.header(sub(v)?)?,
                (2, v) => self.feedback(sub(v)?)?,
                (3, v) => self.planned(sub(v)?)?,
                (4, v) => state(&mut self.motor_state, sub(v)?)?,
                (5, v) => state(&mut self.mci_state, sub(v)?)?,
                (8, v) => state(&mut self.rapid_state, sub(v)?)?,
                (9, v) => force(&mut self.force, sub(v)?),
                (10, v) => self.utilization = Some(double(v)?),
                (11, v) => self.move_index = Some(uint(v)? as u32),
                (12..=14, _) => self.rw7_extras = true,
                _ => {}
            }
        }
        Ok(())
    }

    fn header(&mut self, msg: &[u8]) -> Result<(), &'static str> {
        for f in fields(msg) {
            match f? {
                (1, v) => self.seqno = Some(uint(v)? as u32),
                (2, v) => self.tm = Some(uint(v)? as u32),
                (3, v) => self.mtype = Some(uint(v)? as i32),
                _ => {}
            }
        }
        Ok(())
    }

    fn feedback(&mut self, msg: &[u8]) -> Result<(), &'static str> {
        self.has_feedback = true;
        for f in fields(msg) {
            match f? {
                (1, v) => joints(&mut self.joints, sub(v)?)?,
                (2, v) => pose(&mut self.pos, Some(&mut self.orient), sub(v)?)?,
                (4, v) => pair(&mut self.clock, sub(v)?)?,
                (5, v) => pair(&mut self.timestamp, sub(v)?)?,
                _ => {}
            }
        }
        Ok(())
    }

    fn planned(&mut self, msg: &[u8]) -> Result<(), &'static str> {
        for f in fields(msg) {
            match f? {
                (1, v) => joints(&mut self.planned_joints, sub(v)?)?,
                (2, v) => pose(&mut self.planned_pos, None, sub(v)?)?,
                _ => {}
            }
        }
        Ok(())
    }

    /// The header sequence number (present: checked by [`RobotView::decode`]).
    pub fn seq(&self) -> u32 {
        self.seqno.unwrap_or(0)
    }

    /// The controller clock `EgmClock` in seconds.
    pub fn clock_s(&self) -> Option<f64> {
        self.clock.map(|(s, us)| s as f64 + us as f64 * 1e-6)
    }
}

/// One external sensor sample (`ilc.sensor.SensorSample`) read without allocating: its time
/// stamp, s, and its values written into `values` (which must be exactly as long as the sample).
pub fn decode_sample_into(bytes: &[u8], values: &mut [f64]) -> Result<f64, &'static str> {
    if bytes.is_empty() || bytes.len() > MAX_DATAGRAM {
        return Err("empty or oversized sensor datagram");
    }
    let mut time = None;
    let mut count = 0;
    for f in fields(bytes) {
        match f? {
            (2, v) => time = Some(double(v)?),
            (3, v) => each_double(v, |x| {
                *values.get_mut(count).ok_or("too many values")? = x;
                count += 1;
                Ok(())
            })?,
            _ => {}
        }
    }
    if count != values.len() {
        return Err("wrong number of values");
    }
    match time {
        Some(t) if t.is_finite() => Ok(t),
        _ => Err("no finite time stamp"),
    }
}
