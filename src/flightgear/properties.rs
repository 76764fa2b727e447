//! The multiplayer property-id table of FlightGear 2020.3 (`sIdPropertyList`
//! in `src/MultiPlayer/multiplaymgr.cxx`; identical on `next`), as facts:
//! each id's property type and the form protocol V2 transmits it in.
//! Summarised in `docs/flightgear-mp.md` ("Properties").
//!
//! The decoder needs this to know how long a classic value is (strings) and
//! how to scale a packed short; the encoder needs it to pick the wire form.

/// The property's type in FlightGear's property tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PropType {
    Int,
    Bool,
    Float,
    String,
}

/// How protocol V2 puts the value on the wire ("TransmitAs").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    /// Classic id + value word (strings: the V2 packed string form).
    AsIs,
    /// Packed: id in the high half, an int16 in the low half.
    ShortInt,
    /// Packed int16 scaled by 32767 (range ±1).
    ShortNorm,
    /// Packed int16 scaled by 10, 100, 1000 or 10000 (`TT_SHORT_FLOAT_1..4`).
    ShortFloat(u8),
    /// Never transmitted (receive-side helper ids).
    NoSend,
    /// One of the three bool-array blocks; the word after the id is a bit mask.
    BoolArray,
}

impl Wire {
    /// Whether V2 sends this id as a single packed 32-bit word.
    #[must_use]
    pub fn is_short(self) -> bool {
        matches!(self, Wire::ShortInt | Wire::ShortNorm | Wire::ShortFloat(_))
    }

    /// Scale between the value and the int16 on the wire (v = trunc(x·scale)).
    #[must_use]
    pub fn scale(self) -> f32 {
        match self {
            Wire::ShortNorm => 32767.0,
            Wire::ShortFloat(n) => 10f32.powi(i32::from(n)),
            _ => 1.0,
        }
    }
}

/// One entry of the id table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PropDef {
    pub id: u32,
    pub ty: PropType,
    pub wire: Wire,
}

/// Base ids of the three bool-array blocks; bit i of a block's mask is the
/// bool at id base + i, i = 0..=30.
pub const BOOL_ARRAY_BASES: [u32; 3] = [11_000, 11_040, 11_080];

/// Looks up an id. `None` means FlightGear does not know it either, and a
/// receiver discards the rest of the packet's properties at that point.
#[must_use]
pub fn lookup(id: u32) -> Option<PropDef> {
    use PropType::*;
    use Wire::*;
    let (ty, wire) = match id {
        10 => (Int, ShortInt),
        100..=107 | 109..=112 => (Float, ShortNorm),
        108 => (String, AsIs),
        120 => (Int, NoSend),
        200..=241 if id % 10 <= 1 => (Float, ShortNorm),
        300..=392 if id % 10 <= 2 => (Float, ShortFloat(1)),
        800 | 801 => (Float, ShortFloat(1)),
        810..=813 | 820..=823 | 830 | 831 => (Float, ShortFloat(3)),
        904 | 930 | 932 => (Bool, AsIs),
        905 => (String, AsIs),
        900..=909 | 931 | 933..=935 => (Float, AsIs),
        1001..=1004 => (Float, ShortFloat(4)),
        1005 => (Float, ShortFloat(3)),
        1006 => (Bool, ShortInt),
        1100 => (Int, AsIs),
        1101 | 1200 | 1400 => (String, AsIs),
        1201 | 1300 | 1500 | 1503 | 1505 => (Int, ShortInt),
        1501 => (Int, AsIs),
        1502 | 1504 => (Bool, ShortInt),
        10001 => (String, NoSend),
        10002 | 10100..=10119 => (String, AsIs),
        10200..=10239 => (Float, AsIs),
        10300..=10319 => (Int, AsIs),
        10500..=10579 => (Int, ShortInt),
        11000 | 11040 | 11080 => (Bool, BoolArray),
        11001..=11030 | 11041..=11070 | 11081..=11110 => (Bool, NoSend),
        11990 => (Int, ShortInt),
        12000..=12029 => (String, AsIs),
        12200..=12229 => (Int, ShortInt),
        13000 => (Int, ShortInt),
        13001 => (Int, AsIs),
        13002 => (Int, ShortNorm),
        _ => return None,
    };
    Some(PropDef { id, ty, wire })
}

/// The property path relative to `/ai/models/multiplayer[i]/` on the
/// receiving FlightGear, for the ids this program sends or reads back.
#[must_use]
pub fn path(id: u32) -> Option<String> {
    Some(match id {
        1300 => "tanker".into(),
        10002 => "sim/multiplay/chat".into(),
        10100..=10119 => format!("sim/multiplay/generic/string[{}]", id - 10100),
        10200..=10239 => format!("sim/multiplay/generic/float[{}]", id - 10200),
        10300..=10319 => format!("sim/multiplay/generic/int[{}]", id - 10300),
        10500..=10579 => format!("sim/multiplay/generic/short[{}]", id - 10500),
        11000..=11030 => format!("sim/multiplay/generic/bool[{}]", id - 11000),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_facts_from_the_reference() {
        assert_eq!(lookup(1300).map(|d| d.wire), Some(Wire::ShortInt));
        assert_eq!(lookup(10200).map(|d| (d.ty, d.wire)), Some((PropType::Float, Wire::AsIs)));
        assert_eq!(lookup(10239).map(|d| d.ty), Some(PropType::Float));
        assert_eq!(lookup(10240), None);
        assert_eq!(lookup(9999), None);
        assert_eq!(lookup(202), None, "only compression and position exist per gear");
        assert_eq!(lookup(100).map(|d| d.wire.scale()), Some(32767.0));
        assert_eq!(lookup(1001).map(|d| d.wire.scale()), Some(10000.0));
        assert_eq!(lookup(300).map(|d| d.wire.scale()), Some(10.0));
        assert_eq!(path(10201).as_deref(), Some("sim/multiplay/generic/float[1]"));
    }
}
