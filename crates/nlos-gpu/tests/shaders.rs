//! Every WGSL shader parses and validates with naga (the compiler wgpu uses), without a GPU;
//! and every `.wgsl` file in `shaders/` is one the crate compiles in.

use std::collections::BTreeSet;

#[test]
fn every_shader_validates_with_naga() {
    for (name, src) in nlos_gpu::shaders::ALL {
        let module = naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        assert!(
            !module.entry_points.is_empty(),
            "{name}: no compute entry point"
        );
    }
}

#[test]
fn every_wgsl_file_is_compiled_in() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shaders");
    let on_disk: BTreeSet<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.ends_with(".wgsl").then_some(name)
        })
        .collect();
    let compiled: BTreeSet<String> = nlos_gpu::shaders::ALL
        .iter()
        .map(|(n, _)| n.to_string())
        .collect();
    assert_eq!(on_disk, compiled);
    for (name, src) in nlos_gpu::shaders::ALL {
        assert_eq!(
            std::fs::read_to_string(format!("{dir}/{name}")).unwrap(),
            src,
            "{name}"
        );
    }
}
