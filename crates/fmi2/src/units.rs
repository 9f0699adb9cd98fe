//! Unit definitions for `UnitDefinitions`: every unit a variable uses must be declared with its
//! SI base-unit exponents and factor (value in SI = factor * value + offset).
//!
//! [`UNITS`] covers the units of this project; a model adds others through
//! [`ModelInfo::extra_units`](crate::ModelInfo::extra_units).

/// `<BaseUnit>`: exponents of the SI base units (and rad), factor and offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaseUnit {
    /// kilogram exponent
    pub kg: i8,
    /// metre exponent
    pub m: i8,
    /// second exponent
    pub s: i8,
    /// ampere exponent
    pub a: i8,
    /// kelvin exponent
    pub k: i8,
    /// mole exponent
    pub mol: i8,
    /// candela exponent
    pub cd: i8,
    /// radian exponent
    pub rad: i8,
    /// SI value = factor * value + offset
    pub factor: f64,
    /// SI value = factor * value + offset
    pub offset: f64,
}

impl BaseUnit {
    /// Dimensionless, factor 1: start from this and set the exponents.
    pub const ONE: BaseUnit = BaseUnit {
        kg: 0,
        m: 0,
        s: 0,
        a: 0,
        k: 0,
        mol: 0,
        cd: 0,
        rad: 0,
        factor: 1.0,
        offset: 0.0,
    };

    /// The exponents and their XML attribute names, in XSD order.
    pub(crate) fn exponents(&self) -> [(&'static str, i8); 8] {
        [
            ("kg", self.kg),
            ("m", self.m),
            ("s", self.s),
            ("A", self.a),
            ("K", self.k),
            ("mol", self.mol),
            ("cd", self.cd),
            ("rad", self.rad),
        ]
    }
}

/// A named unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unit {
    /// The name used in `Real@unit`, e.g. `"mm"`.
    pub name: &'static str,
    /// Its definition in SI base units.
    pub base: BaseUnit,
}

const fn unit(name: &'static str, kg: i8, m: i8, s: i8, a: i8, rad: i8, factor: f64) -> Unit {
    Unit {
        name,
        base: BaseUnit {
            kg,
            m,
            s,
            a,
            rad,
            factor,
            ..BaseUnit::ONE
        },
    }
}

/// The layer's unit table.
pub const UNITS: &[Unit] = &[
    //    name        kg  m   s   A  rad factor
    unit("m", 0, 1, 0, 0, 0, 1.0),
    unit("mm", 0, 1, 0, 0, 0, 1e-3),
    unit("m2", 0, 2, 0, 0, 0, 1.0),
    unit("mm2", 0, 2, 0, 0, 0, 1e-6),
    unit("s", 0, 0, 1, 0, 0, 1.0),
    unit("ms", 0, 0, 1, 0, 0, 1e-3),
    unit("s2", 0, 0, 2, 0, 0, 1.0),
    unit("Hz", 0, 0, -1, 0, 0, 1.0),
    unit("1/s", 0, 0, -1, 0, 0, 1.0),
    unit("rad", 0, 0, 0, 0, 1, 1.0),
    unit("rad/s", 0, 0, -1, 0, 1, 1.0),
    unit("rad/s2", 0, 0, -2, 0, 1, 1.0),
    unit("m/s", 0, 1, -1, 0, 0, 1.0),
    unit("mm/s", 0, 1, -1, 0, 0, 1e-3),
    unit("m/s2", 0, 1, -2, 0, 0, 1.0),
    unit("mm/s2", 0, 1, -2, 0, 0, 1e-3),
    unit("kg", 1, 0, 0, 0, 0, 1.0),
    unit("kg.m2", 1, 2, 0, 0, 0, 1.0),
    unit("N", 1, 1, -2, 0, 0, 1.0),
    unit("kN", 1, 1, -2, 0, 0, 1e3),
    unit("N.m", 1, 2, -2, 0, 0, 1.0),
    unit("kN.m", 1, 2, -2, 0, 0, 1e3),
    unit("N/m", 1, 0, -2, 0, 0, 1.0),
    unit("N/mm", 1, 0, -2, 0, 0, 1e3),
    unit("N.s/m", 1, 0, -1, 0, 0, 1.0),
    unit("N.m/rad", 1, 2, -2, 0, -1, 1.0),
    unit("V", 1, 2, -3, -1, 0, 1.0),
    unit("A", 0, 0, 0, 1, 0, 1.0),
    unit("mm/V", -1, -1, 3, 1, 0, 1e-3),
    unit("V/mm", 1, 1, -3, -1, 0, 1e3),
];

/// The unit with this name, from `extra` or the layer's table.
pub fn find<'a>(name: &str, extra: &'a [Unit]) -> Option<&'a Unit> {
    extra.iter().chain(UNITS).find(|u| u.name == name)
}

/// The name of the unit `name` if [`UNITS`] declares it (a model with units named at run time, by
/// a rig file, gives a variable a unit only where the layer can declare it).
pub fn known(name: &str) -> Option<&'static str> {
    UNITS.iter().find(|u| u.name == name).map(|u| u.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_names_are_unique() {
        for (i, a) in UNITS.iter().enumerate() {
            assert!(
                UNITS[i + 1..].iter().all(|b| b.name != a.name),
                "{} twice",
                a.name
            );
        }
    }

    #[test]
    fn volt_is_kg_m2_per_s3_a() {
        let v = find("V", &[]).unwrap().base;
        assert_eq!((v.kg, v.m, v.s, v.a, v.factor), (1, 2, -3, -1, 1.0));
        assert_eq!(find("mm", &[]).unwrap().base.factor, 1e-3);
        assert!(find("furlong", &[]).is_none());
    }
}
