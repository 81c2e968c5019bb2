//! The GPU buffers' layout, checked against the kernel as naga parses it (no GPU needed):
//! the uniform's Pod struct against `struct Chunk`, and every offset and stride the host
//! uses against the constants the kernel sees. Both precisions must parse and validate.

use crate::common::*;
use std::mem::offset_of;
use vbisweep::backend::gpu::{ChunkUniform, Precision, kernel_source};

fn module(precision: Precision) -> (naga::Module, Vec<(String, usize)>) {
    module_of(
        &paper_car("iterative", "", "", "speed = [1.0, 2.0]"),
        precision,
    )
}

/// A train of sprung vehicles (the kernel's SPRUNG variant): two rail vehicles.
const SPRUNG: &str = "[structure]\nkind = \"beam\"\nspans = [20.0, 20.0]\nelements_per_span = 10\nsection = { EI = 5.0e10, mass_per_length = 15000.0 }\nmodes = 3\n[car]\nmodel = \"rail_vehicle\"\nmass = 40000.0\npitch_inertia = 2.0e6\naxle_spacing = 2.5\ncontact_stiffness = 1.4e9\nvehicles = 2\nvehicle_spacing = 25.0\n[car.suspension]\nunsprung_mass = 1800.0\nstiffness = 2.4e6\nbogie_mass = 3000.0\nbogie_pitch_inertia = 3900.0\nbogie_spacing = 17.5\nsecondary_stiffness = 1.0e6\n[motion]\nspeed = 50\n[solver]\ndt = 1e-3\n";

fn module_of(text: &str, precision: Precision) -> (naga::Module, Vec<(String, usize)>) {
    let s = sweep(text);
    let (src, consts) = kernel_source(&s, precision);
    let module =
        naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    let caps = naga::valid::Capabilities::FLOAT64;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{precision:?} kernel does not validate: {e:?}"));
    (module, consts)
}

#[test]
fn chunk_uniform_matches_the_wgsl_struct() {
    let (m, _) = module(Precision::F32);
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("Chunk"))
        .expect("struct Chunk");
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        panic!("Chunk is not a struct")
    };
    assert_eq!(*span as usize, std::mem::size_of::<ChunkUniform>());
    let rust = [
        ("first_step", offset_of!(ChunkUniform, first_step)),
        ("count", offset_of!(ChunkUniform, count)),
        ("scenarios", offset_of!(ChunkUniform, scenarios)),
        ("probe", offset_of!(ChunkUniform, probe)),
        ("profile_stride", offset_of!(ChunkUniform, profile_stride)),
        ("pad0", offset_of!(ChunkUniform, pad)),
        ("pad1", offset_of!(ChunkUniform, pad) + 4),
        ("pad2", offset_of!(ChunkUniform, pad) + 8),
    ];
    assert_eq!(members.len(), rust.len());
    for (mem, (name, off)) in members.iter().zip(rust) {
        assert_eq!(mem.name.as_deref(), Some(name));
        assert_eq!(mem.offset as usize, off, "{name}");
    }
}

#[test]
fn kernel_constants_are_the_host_layout_in_both_precisions() {
    for (text, precision) in [
        (None, Precision::F32),
        (None, Precision::F64),
        (Some(SPRUNG), Precision::F32),
        (Some(SPRUNG), Precision::F64),
    ] {
        let (m, consts) = match text {
            None => module(precision),
            Some(t) => module_of(t, precision),
        };
        if text.is_some() {
            // The sprung sizes: 2 vehicles of 10 DOFs and 4 wheelsets, at most 6 wheelsets
            // on the 40 m beam at once (0, 2.5, 17.5, 20, 25, 27.5 m behind the first).
            let get = |n: &str| consts.iter().find(|c| c.0 == n).map(|c| c.1);
            assert_eq!(
                [get("SV"), get("SC"), get("VD"), get("VC"), get("MM")],
                [Some(2), Some(8), Some(10), Some(4), Some(6)]
            );
        }
        for (name, value) in consts {
            let (_, c) = m
                .constants
                .iter()
                .find(|(_, c)| c.name.as_deref() == Some(name.as_str()))
                .unwrap_or_else(|| panic!("{name} missing"));
            let naga::Expression::Literal(naga::Literal::U32(v)) = m.global_expressions[c.init]
            else {
                panic!("{name} is not a u32 literal")
            };
            assert_eq!(v as usize, value, "{precision:?} {name}");
        }
    }
}
