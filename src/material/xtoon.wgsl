// XToonMaterial: looks the fragment's tone up in a 3D tone volume whose
// coordinates come from lighting, view and per-vertex geometry
// (Byun & Jung 2011, extending X-Toon). The coordinate maths lives in
// `xtoon_functions.wgsl`; this file gathers the inputs.

#import bevy_pbr::{
    mesh_functions,
    mesh_bindings::mesh,
    mesh_types::MESH_FLAGS_SHADOW_RECEIVER_BIT,
    mesh_view_bindings::{view, lights, clustered_lights},
    mesh_view_types::{
        DIRECTIONAL_LIGHT_FLAGS_SHADOWS_ENABLED_BIT,
        POINT_LIGHT_FLAGS_SHADOWS_ENABLED_BIT,
        POINT_LIGHT_FLAGS_SPOT_LIGHT_Y_NEGATIVE,
    },
    clustered_forward,
    shadows,
    skinning,
    morph::{morph_position, morph_normal},
    view_transformations::position_world_to_clip,
}
#import bevy_xtoon::functions as xtoon

#ifdef TONEMAP_IN_SHADER
#import bevy_core_pipeline::tonemapping::tone_mapping
#endif

// Mirrors `XToonMaterialUniform` in `src/material/mod.rs`.
struct XToonMaterial {
    base_color: vec4<f32>,
    x_axis: xtoon::XToonAxis,
    y_axis: xtoon::XToonAxis,
    z_axis: xtoon::XToonAxis,
    depth_range: vec2<f32>,
    screen_tile_px: f32,
    alpha_cutoff: f32,
    fallback_curvature: f32,
    fallback_saliency: f32,
    ambient: f32,
    light_combine: u32,
    flags: u32,
}

const FLAG_BASE_COLOR_TEXTURE: u32 = 1u;
const FLAG_ALPHA_ADD: u32 = 2u;
const FLAG_FORCE_OPAQUE_ALPHA: u32 = 4u;
const FLAG_NO_HEADLIGHT: u32 = 8u;

@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> material: XToonMaterial;
@group(#{MATERIAL_BIND_GROUP}) @binding(1) var tone_volume: texture_3d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(2) var tone_sampler: sampler;
@group(#{MATERIAL_BIND_GROUP}) @binding(3) var base_color_texture: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(4) var base_color_sampler: sampler;

// Locations 0-7 follow bevy_pbr::forward_io so the mesh pipeline's vertex
// layout fits; the X-Toon attributes sit above them.
struct Vertex {
    @builtin(instance_index) instance_index: u32,
    @location(0) position: vec3<f32>,
#ifdef VERTEX_NORMALS
    @location(1) normal: vec3<f32>,
#endif
#ifdef VERTEX_UVS_A
    @location(2) uv: vec2<f32>,
#endif
#ifdef VERTEX_COLORS
    @location(5) color: vec4<f32>,
#endif
#ifdef SKINNED
    @location(6) joint_indices: vec4<u32>,
    @location(7) joint_weights: vec4<f32>,
#endif
#ifdef XTOON_CURVATURE
    @location(8) curvature: f32,
#endif
#ifdef XTOON_SALIENCY
    @location(9) saliency: f32,
#endif
#ifdef MORPH_TARGETS
    @builtin(vertex_index) index: u32,
#endif
}

struct XToonVertexOutput {
    @builtin(position) position: vec4<f32>,
    @location(0) world_position: vec4<f32>,
    @location(1) world_normal: vec3<f32>,
#ifdef VERTEX_UVS_A
    @location(2) uv: vec2<f32>,
#endif
#ifdef VERTEX_COLORS
    @location(5) color: vec4<f32>,
#endif
    @location(6) @interpolate(flat) instance_index: u32,
    @location(8) curvature: f32,
    @location(9) saliency: f32,
}

#ifdef MORPH_TARGETS
fn morph_vertex(vertex_in: Vertex, instance_index: u32) -> Vertex {
    var vertex = vertex_in;
    let first_vertex = mesh[instance_index].first_vertex_index;
    let vertex_index = vertex.index - first_vertex;
    let weight_count = bevy_pbr::morph::layer_count(instance_index);
    for (var i: u32 = 0u; i < weight_count; i++) {
        let weight = bevy_pbr::morph::weight_at(i, instance_index);
        if weight == 0.0 {
            continue;
        }
        vertex.position += weight * morph_position(vertex_index, i, instance_index);
#ifdef VERTEX_NORMALS
        vertex.normal += weight * morph_normal(vertex_index, i, instance_index);
#endif
    }
    return vertex;
}
#endif

@vertex
fn vertex(vertex_no_morph: Vertex) -> XToonVertexOutput {
    var out: XToonVertexOutput;

#ifdef MORPH_TARGETS
    var vertex = morph_vertex(vertex_no_morph, vertex_no_morph.instance_index);
#else
    var vertex = vertex_no_morph;
#endif

#ifdef SKINNED
    let world_from_local = skinning::skin_model(
        vertex.joint_indices,
        vertex.joint_weights,
        vertex_no_morph.instance_index,
    );
#else
    let world_from_local = mesh_functions::get_world_from_local(vertex_no_morph.instance_index);
#endif

#ifdef VERTEX_NORMALS
#ifdef SKINNED
    out.world_normal = skinning::skin_normals(world_from_local, vertex.normal);
#else
    out.world_normal = mesh_functions::mesh_normal_local_to_world(
        vertex.normal,
        vertex_no_morph.instance_index,
    );
#endif
#else
    // Replaced by a face normal in the fragment shader.
    out.world_normal = vec3<f32>(0.0);
#endif

    out.world_position = mesh_functions::mesh_position_local_to_world(
        world_from_local,
        vec4<f32>(vertex.position, 1.0),
    );
    out.position = position_world_to_clip(out.world_position.xyz);

#ifdef VERTEX_UVS_A
    out.uv = vertex.uv;
#endif
#ifdef VERTEX_COLORS
    out.color = vertex.color;
#endif
    out.instance_index = vertex_no_morph.instance_index;

    // Meshes without the attributes get the material's documented fallbacks.
#ifdef XTOON_CURVATURE
    out.curvature = vertex.curvature;
#else
    out.curvature = material.fallback_curvature;
#endif
#ifdef XTOON_SALIENCY
    out.saliency = vertex.saliency;
#else
    out.saliency = material.fallback_saliency;
#endif
    return out;
}

fn view_z_of(world_position: vec4<f32>) -> f32 {
    return dot(vec4<f32>(
        view.view_from_world[0].z,
        view.view_from_world[1].z,
        view.view_from_world[2].z,
        view.view_from_world[3].z,
    ), world_position);
}

// Folds every light reaching the fragment into one shadowed (n·l, highlight)
// pair, so several lights never add bands of their own. With no light at all
// in the fragment's cluster the camera acts as a headlight.
fn gather_lighting(
    world_position: vec4<f32>,
    n: vec3<f32>,
    v: vec3<f32>,
    view_z: f32,
    frag_coord: vec2<f32>,
    is_orthographic: bool,
    receives_shadows: bool,
) -> vec2<f32> {
    var acc = xtoon::empty_accumulator();
    var light_count = 0u;
    let p = world_position.xyz;

    let cluster_index = clustered_forward::view_fragment_cluster_index(frag_coord, view_z, is_orthographic);
    let ranges = clustered_forward::unpack_clusterable_object_index_ranges(cluster_index);

    // Point lights.
    for (var i = ranges.first_point_light_index_offset; i < ranges.first_spot_light_index_offset; i++) {
        let light_id = clustered_forward::get_clusterable_object_id(i);
        let light = &clustered_lights.data[light_id];
        let to_light = (*light).position_radius.xyz - p;
        let l = normalize(to_light);
        let weight = xtoon::luminance((*light).color_inverse_square_range.rgb)
            * point_attenuation(dot(to_light, to_light), (*light).color_inverse_square_range.w);
        var shadow = 1.0;
        if receives_shadows && ((*light).flags & POINT_LIGHT_FLAGS_SHADOWS_ENABLED_BIT) != 0u {
            shadow = shadows::fetch_point_shadow(light_id, world_position, n, frag_coord);
        }
        acc = xtoon::accumulate_light(acc, weight, dot(n, l), xtoon::highlight_term(n, l, v), shadow);
        light_count++;
    }

    // Spot lights: point-light falloff times the cone.
    for (var i = ranges.first_spot_light_index_offset; i < ranges.first_reflection_probe_index_offset; i++) {
        let light_id = clustered_forward::get_clusterable_object_id(i);
        let light = &clustered_lights.data[light_id];
        let to_light = (*light).position_radius.xyz - p;
        let l = normalize(to_light);
        var spot_dir = vec3<f32>((*light).light_custom_data.x, 0.0, (*light).light_custom_data.y);
        spot_dir.y = sqrt(max(0.0, 1.0 - spot_dir.x * spot_dir.x - spot_dir.z * spot_dir.z));
        if ((*light).flags & POINT_LIGHT_FLAGS_SPOT_LIGHT_Y_NEGATIVE) != 0u {
            spot_dir.y = -spot_dir.y;
        }
        let cone = clamp(dot(-spot_dir, l) * (*light).light_custom_data.z + (*light).light_custom_data.w, 0.0, 1.0);
        let weight = xtoon::luminance((*light).color_inverse_square_range.rgb)
            * point_attenuation(dot(to_light, to_light), (*light).color_inverse_square_range.w)
            * cone * cone;
        var shadow = 1.0;
        if receives_shadows && ((*light).flags & POINT_LIGHT_FLAGS_SHADOWS_ENABLED_BIT) != 0u {
            shadow = shadows::fetch_spot_shadow(light_id, world_position, n, (*light).shadow_map_near_z, frag_coord);
        }
        acc = xtoon::accumulate_light(acc, weight, dot(n, l), xtoon::highlight_term(n, l, v), shadow);
        light_count++;
    }

    // Directional lights.
    let n_directional = lights.n_directional_lights;
    for (var i = 0u; i < n_directional; i++) {
        let light = &lights.directional_lights[i];
        let l = (*light).direction_to_light;
        let weight = xtoon::luminance((*light).color.rgb);
        var shadow = 1.0;
        if receives_shadows && ((*light).flags & DIRECTIONAL_LIGHT_FLAGS_SHADOWS_ENABLED_BIT) != 0u {
            shadow = shadows::fetch_directional_shadow(i, world_position, n, view_z, frag_coord);
        }
        acc = xtoon::accumulate_light(acc, weight, dot(n, l), xtoon::highlight_term(n, l, v), shadow);
        light_count++;
    }

    if light_count == 0u && (material.flags & FLAG_NO_HEADLIGHT) == 0u {
        acc = xtoon::accumulate_light(acc, 1.0, dot(n, v), xtoon::highlight_term(n, v, v), 1.0);
    }
    return xtoon::resolve_lighting(acc, material.light_combine);
}

// Bevy's inverse-square falloff with its smooth cut-off at the light's range.
fn point_attenuation(distance_squared: f32, inverse_range_squared: f32) -> f32 {
    let factor = distance_squared * inverse_range_squared;
    let smooth_factor = clamp(1.0 - factor * factor, 0.0, 1.0);
    return smooth_factor * smooth_factor / max(distance_squared, 0.0001);
}

@fragment
fn fragment(in: XToonVertexOutput, @builtin(front_facing) is_front: bool) -> @location(0) vec4<f32> {
    let world_position = in.world_position.xyz;
    let is_orthographic = view.clip_from_view[3].w == 1.0;
    var v: vec3<f32>;
    if is_orthographic {
        v = normalize(vec3<f32>(view.view_from_world[0].z, view.view_from_world[1].z, view.view_from_world[2].z));
    } else {
        v = normalize(view.world_position.xyz - world_position);
    }

#ifdef VERTEX_NORMALS
    var n = normalize(in.world_normal);
    if !is_front {
        n = -n;
    }
#else
    // Face normal, turned towards the viewer.
    var n = normalize(cross(dpdx(world_position), dpdy(world_position)));
    if dot(n, v) < 0.0 {
        n = -n;
    }
#endif

    var base = material.base_color;
#ifdef VERTEX_UVS_A
    let texel = textureSample(base_color_texture, base_color_sampler, in.uv);
    if (material.flags & FLAG_BASE_COLOR_TEXTURE) != 0u {
        base = base * texel;
    }
#endif
#ifdef VERTEX_COLORS
    base = base * in.color;
#endif

    let view_z = view_z_of(in.world_position);
    let receives_shadows = (mesh[in.instance_index].flags & MESH_FLAGS_SHADOW_RECEIVER_BIT) != 0u;
    let lighting = gather_lighting(
        in.world_position, n, v, view_z, in.position.xy, is_orthographic, receives_shadows,
    );

    var inputs: xtoon::ToneInputs;
    inputs.n_dot_l = xtoon::apply_ambient(lighting.x, material.ambient);
    inputs.n_dot_v = clamp(dot(n, v), 0.0, 1.0);
    inputs.highlight = lighting.y;
    inputs.depth = -view_z;
    inputs.frag_xy = in.position.xy - view.viewport.xy;
    inputs.viewport_size = view.viewport.zw;
    inputs.world_position = world_position;
    inputs.curvature = in.curvature;
    inputs.saliency = in.saliency;

    let coords = xtoon::tone_coordinates(
        material.x_axis,
        material.y_axis,
        material.z_axis,
        inputs,
        material.screen_tile_px,
        material.depth_range,
    );
    // Explicit level: screen-tone coordinates jump at tile edges, which would
    // otherwise pick a wrong mip there.
    let tone = textureSampleLevel(tone_volume, tone_sampler, coords, 0.0);
    var color = tone * base;

#ifdef MAY_DISCARD
    if color.a < material.alpha_cutoff {
        discard;
    }
#endif
    if (material.flags & FLAG_FORCE_OPAQUE_ALPHA) != 0u {
        color.a = 1.0;
    }

#ifdef TONEMAP_IN_SHADER
    color = tone_mapping(color, view.color_grading);
#endif

#ifdef BLEND_PREMULTIPLIED_ALPHA
    if (material.flags & FLAG_ALPHA_ADD) != 0u {
        color = vec4<f32>(color.rgb * color.a, 0.0);
    }
#endif
#ifdef BLEND_MULTIPLY
    color = vec4<f32>(color.rgb * color.a, color.a);
#endif
    return color;
}
