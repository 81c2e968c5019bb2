//! The GPU buffers' layout, checked against the kernel as naga parses it (no GPU needed):
//! the uniform's Pod struct against `struct Chunk`, and every offset and stride the host
//! uses against the constants the kernel sees. Both precisions must parse and validate.

use crate::common::*;
use std::mem::offset_of;
use vbisweep::backend::gpu::{ChunkUniform, Precision, kernel_source};

fn module(precision: Precision) -> (naga::Module, Vec<(String, usize)>) {
    let s = sweep(&paper_car("iterative", "", "", "speed = [1.0, 2.0]"));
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
        ("_pad", offset_of!(ChunkUniform, _pad)),
    ];
    assert_eq!(members.len(), rust.len());
    for (mem, (name, off)) in members.iter().zip(rust) {
        assert_eq!(mem.name.as_deref(), Some(name));
        assert_eq!(mem.offset as usize, off, "{name}");
    }
}

#[test]
fn kernel_constants_are_the_host_layout_in_both_precisions() {
    for precision in [Precision::F32, Precision::F64] {
        let (m, consts) = module(precision);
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
