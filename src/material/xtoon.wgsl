// XToonMaterial: looks the fragment's tone up in a 3D tone volume whose
// coordinates come from lighting, view and per-vertex geometry
// (Byun & Jung 2011, extending X-Toon). The coordinate maths lives in
// `xtoon_functions.wgsl`; this file gathers the inputs.

#import bevy_pbr::{
    mesh_functions,
    mesh_bindings::mesh,
    mesh_types::MESH_FLAGS_SHADOW_RECEIVER_BIT,
    mesh_view_bindings::{view, lights, clustered_lights},
    mesh_view_types,
    mesh_view_types::{
        DIRECTIONAL_LIGHT_FLAGS_SHADOWS_ENABLED_BIT,
        POINT_LIGHT_FLAGS_SHADOWS_ENABLED_BIT,
        POINT_LIGHT_FLAGS_SPOT_LIGHT_Y_NEGATIVE,
    },
    clustered_forward,
    shadows,
    skinning,
    morph::{morph_position, morph_normal, morph_tangent},
    view_transformations::{position_world_to_clip, position_world_to_view},
}
#ifdef DISTANCE_FOG
#import bevy_pbr::{fog, mesh_view_bindings::fog as view_fog}
#endif
#import bevy_xtoon::functions as xtoon

#ifdef TONEMAP_IN_SHADER
#import bevy_core_pipeline::tonemapping::tone_mapping
#endif

// Mirrors `XToonMaterialUniform` in `src/material/mod.rs`.
struct XToonMaterial {
    base_color: vec4<f32>,
    emissive: vec4<f32>,
    uv_transform: mat3x3<f32>,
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
    // Bit i set: texture i (base colour, emissive, normal map, occlusion) reads UV_1.
    uv_channels: u32,
}

const FLAG_BASE_COLOR_TEXTURE: u32 = 1u;
const FLAG_ALPHA_ADD: u32 = 2u;
const FLAG_FORCE_OPAQUE_ALPHA: u32 = 4u;
const FLAG_NO_HEADLIGHT: u32 = 8u;
const FLAG_EMISSIVE_TEXTURE: u32 = 16u;
const FLAG_NORMAL_MAP: u32 = 32u;
const FLAG_FLIP_NORMAL_MAP_Y: u32 = 64u;
const FLAG_OCCLUSION_TEXTURE: u32 = 128u;
const FLAG_UNLIT: u32 = 256u;
const FLAG_FOG: u32 = 512u;
const FLAG_SCENE_AMBIENT: u32 = 1024u;
const FLAG_TONEMAP: u32 = 2048u;

const TEXTURE_BASE_COLOR: u32 = 0u;
const TEXTURE_EMISSIVE: u32 = 1u;
const TEXTURE_NORMAL_MAP: u32 = 2u;
const TEXTURE_OCCLUSION: u32 = 3u;

@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> material: XToonMaterial;
@group(#{MATERIAL_BIND_GROUP}) @binding(1) var tone_volume: texture_3d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(2) var tone_sampler: sampler;
@group(#{MATERIAL_BIND_GROUP}) @binding(3) var base_color_texture: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(4) var base_color_sampler: sampler;
@group(#{MATERIAL_BIND_GROUP}) @binding(5) var emissive_texture: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(6) var emissive_sampler: sampler;
@group(#{MATERIAL_BIND_GROUP}) @binding(7) var normal_map_texture: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(8) var normal_map_sampler: sampler;
@group(#{MATERIAL_BIND_GROUP}) @binding(9) var occlusion_texture: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(10) var occlusion_sampler: sampler;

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
#ifdef VERTEX_UVS_B
    @location(3) uv_b: vec2<f32>,
#endif
#ifdef VERTEX_TANGENTS
    @location(4) tangent: vec4<f32>,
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
#ifdef VERTEX_UVS_B
    @location(3) uv_b: vec2<f32>,
#endif
#ifdef VERTEX_TANGENTS
    @location(4) world_tangent: vec4<f32>,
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
#ifdef VERTEX_TANGENTS
        vertex.tangent += vec4<f32>(weight * morph_tangent(vertex_index, i, instance_index), 0.0);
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
#ifdef VERTEX_UVS_B
    out.uv_b = vertex.uv_b;
#endif
#ifdef VERTEX_TANGENTS
    out.world_tangent = mesh_functions::mesh_tangent_local_to_world(
        world_from_local,
        vertex.tangent,
        vertex_no_morph.instance_index,
    );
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

// Every light reaching a fragment, folded.
struct Lighting {
    // Shadowed (n·l, highlight), see `xtoon::resolve_lighting`.
    folded: vec2<f32>,
    // The lights' colour, brightest channel 1 (`xtoon::resolve_tint`).
    tint: vec3<f32>,
}

// Folds every light reaching the fragment into one shadowed (n·l, highlight)
// pair, so several lights never add bands of their own, and one light colour.
// With no light at all in the fragment's cluster the camera acts as a white
// headlight.
fn gather_lighting(
    world_position: vec4<f32>,
    n: vec3<f32>,
    v: vec3<f32>,
    view_z: f32,
    frag_coord: vec2<f32>,
    is_orthographic: bool,
    receives_shadows: bool,
) -> Lighting {
    var acc = xtoon::empty_accumulator();
    var tint = vec4<f32>(0.0);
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
        tint = xtoon::accumulate_tint(tint, weight, (*light).color_inverse_square_range.rgb, dot(n, l), shadow);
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
        tint = xtoon::accumulate_tint(tint, weight, (*light).color_inverse_square_range.rgb, dot(n, l), shadow);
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
        tint = xtoon::accumulate_tint(tint, weight, (*light).color.rgb, dot(n, l), shadow);
        light_count++;
    }

    if light_count == 0u && (material.flags & FLAG_NO_HEADLIGHT) == 0u {
        acc = xtoon::accumulate_light(acc, 1.0, dot(n, v), xtoon::highlight_term(n, v, v), 1.0);
    }
    var lighting: Lighting;
    lighting.folded = xtoon::resolve_lighting(acc, material.light_combine);
    lighting.tint = xtoon::resolve_tint(tint);
    return lighting;
}

// Bevy's inverse-square falloff with its smooth cut-off at the light's range.
fn point_attenuation(distance_squared: f32, inverse_range_squared: f32) -> f32 {
    let factor = distance_squared * inverse_range_squared;
    let smooth_factor = clamp(1.0 - factor * factor, 0.0, 1.0);
    return smooth_factor * smooth_factor / max(distance_squared, 0.0001);
}

// The UV set texture `texture` reads (bit `texture` of `uv_channels` picks UV_1), after
// the material's `uv_transform`, as StandardMaterial does.
fn texture_uv(in: XToonVertexOutput, texture: u32) -> vec2<f32> {
    var uv = vec2<f32>(0.0);
#ifdef VERTEX_UVS_A
    uv = in.uv;
#endif
#ifdef VERTEX_UVS_B
    if ((material.uv_channels >> texture) & 1u) != 0u {
        uv = in.uv_b;
    }
#endif
    return (material.uv_transform * vec3<f32>(uv, 1.0)).xy;
}

// The normal map's normal: mikktspace with the mesh's tangents as Bevy's StandardMaterial
// does, or a frame from screen-space derivatives of position and UV when the mesh has
// none. `n` is the interpolated vertex normal, before any back-face flip.
fn normal_mapped(in: XToonVertexOutput, n: vec3<f32>, uv: vec2<f32>) -> vec3<f32> {
    var nt = textureSample(normal_map_texture, normal_map_sampler, uv).rgb * 2.0 - 1.0;
    if (material.flags & FLAG_FLIP_NORMAL_MAP_Y) != 0u {
        nt.y = -nt.y;
    }
#ifdef VERTEX_TANGENTS
    let t = in.world_tangent.xyz;
    let b = in.world_tangent.w * cross(n, t);
#else
    // Schüler's cotangent frame: t and b follow dP/du and dP/dv like mikktspace's. His
    // derivation has window y up; WGSL's dpdy runs down, hence the minus signs.
    let p = in.world_position.xyz;
    let dp1 = dpdx(p);
    let dp2 = -dpdy(p);
    let duv1 = dpdx(uv);
    let duv2 = -dpdy(uv);
    let dp2perp = cross(dp2, n);
    let dp1perp = cross(n, dp1);
    var t = dp2perp * duv1.x + dp1perp * duv2.x;
    var b = dp2perp * duv1.y + dp1perp * duv2.y;
    let scale = inverseSqrt(max(max(dot(t, t), dot(b, b)), 1e-20));
    t = t * scale;
    b = b * scale;
#endif
    let mapped = nt.x * t + nt.y * b + nt.z * n;
    if dot(mapped, mapped) <= 0.0 {
        return n;
    }
    return normalize(mapped);
}

// Bevy's distance fog (`bevy_pbr::pbr_functions::apply_fog`), whose module cannot be
// imported here because it declares StandardMaterial's bindings.
#ifdef DISTANCE_FOG
fn apply_distance_fog(input_color: vec4<f32>, world_position: vec3<f32>, frag_coord: vec2<f32>) -> vec4<f32> {
    let view_to_world = world_position - view.world_position.xyz;
    let distance = length(view_to_world);
    var scattering = vec3<f32>(0.0);
    if view_fog.directional_light_color.a > 0.0 {
        let direction = view_to_world / distance;
        let view_z = position_world_to_view(world_position).z;
        let towards_viewer = normalize(-view_to_world);
        for (var i = 0u; i < lights.n_directional_lights; i++) {
            let light = &lights.directional_lights[i];
            var shadow = 1.0;
            if ((*light).flags & DIRECTIONAL_LIGHT_FLAGS_SHADOWS_ENABLED_BIT) != 0u {
                shadow = shadows::fetch_directional_shadow(i, vec4<f32>(world_position, 1.0), towards_viewer, view_z, frag_coord);
            }
            scattering += pow(max(dot(direction, (*light).direction_to_light), 0.0), view_fog.directional_light_exponent)
                * (*light).color.rgb * view.exposure * shadow;
        }
    }
    if view_fog.mode == mesh_view_types::FOG_MODE_LINEAR {
        return fog::linear_fog(view_fog, input_color, distance, scattering);
    } else if view_fog.mode == mesh_view_types::FOG_MODE_EXPONENTIAL {
        return fog::exponential_fog(view_fog, input_color, distance, scattering);
    } else if view_fog.mode == mesh_view_types::FOG_MODE_EXPONENTIAL_SQUARED {
        return fog::exponential_squared_fog(view_fog, input_color, distance, scattering);
    } else if view_fog.mode == mesh_view_types::FOG_MODE_ATMOSPHERIC {
        return fog::atmospheric_fog(view_fog, input_color, distance, scattering);
    }
    return input_color;
}
#endif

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

    // Textures are sampled before any branch that is not uniform, as derivatives need.
    let base_uv = texture_uv(in, TEXTURE_BASE_COLOR);
    let base_texel = textureSample(base_color_texture, base_color_sampler, base_uv);
    let emissive_texel = textureSample(emissive_texture, emissive_sampler, texture_uv(in, TEXTURE_EMISSIVE));
    let occlusion_texel = textureSample(occlusion_texture, occlusion_sampler, texture_uv(in, TEXTURE_OCCLUSION));

#ifdef VERTEX_NORMALS
    // The asset's own normals (split at hard edges, so flat-shaded models stay faceted).
    var n = normalize(in.world_normal);
    if (material.flags & FLAG_NORMAL_MAP) != 0u {
        n = normal_mapped(in, n, texture_uv(in, TEXTURE_NORMAL_MAP));
    }
    // Back faces (seen with `cull_mode: None`) are lit as the side the viewer sees.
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

    // The asset's colour: base colour × texture × vertex colour, as StandardMaterial.
    var base = material.base_color;
    if (material.flags & FLAG_BASE_COLOR_TEXTURE) != 0u {
        base = base * base_texel;
    }
#ifdef VERTEX_COLORS
    base = base * in.color;
#endif
    // Emissive alpha is StandardMaterial's `emissive_exposure_weight`.
    var emissive = material.emissive.rgb * mix(1.0, view.exposure, material.emissive.a);
    if (material.flags & FLAG_EMISSIVE_TEXTURE) != 0u {
        emissive = emissive * emissive_texel.rgb;
    }
    var occlusion = 1.0;
    if (material.flags & FLAG_OCCLUSION_TEXTURE) != 0u {
        // glTF keeps occlusion in the red channel.
        occlusion = occlusion_texel.r;
    }

    var color: vec4<f32>;
    if (material.flags & FLAG_UNLIT) != 0u {
        // An unlit asset material stays unlit: no tone, no lights.
        color = base;
    } else {
        let view_z = view_z_of(in.world_position);
        let receives_shadows = (mesh[in.instance_index].flags & MESH_FLAGS_SHADOW_RECEIVER_BIT) != 0u;
        let lighting = gather_lighting(
            in.world_position, n, v, view_z, in.position.xy, is_orthographic, receives_shadows,
        );

        var inputs: xtoon::ToneInputs;
        inputs.n_dot_l = xtoon::apply_ambient(lighting.folded.x * occlusion, material.ambient);
        inputs.n_dot_v = clamp(dot(n, v), 0.0, 1.0);
        inputs.highlight = lighting.folded.y;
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
        color = vec4<f32>(tone.rgb * base.rgb * lighting.tint, tone.a * base.a);
        if (material.flags & FLAG_SCENE_AMBIENT) != 0u {
            // The scene's AmbientLight, as StandardMaterial's diffuse ambient without
            // its view-dependent BRDF factor: base × ambient colour × brightness × exposure.
            color = vec4<f32>(color.rgb + base.rgb * lights.ambient_color.rgb * view.exposure * occlusion, color.a);
        }
    }
    color = vec4<f32>(color.rgb + emissive * color.a, color.a);

#ifdef MAY_DISCARD
    if color.a < material.alpha_cutoff {
        discard;
    }
#endif
    if (material.flags & FLAG_FORCE_OPAQUE_ALPHA) != 0u {
        color.a = 1.0;
    }

#ifdef DISTANCE_FOG
    if (material.flags & FLAG_FOG) != 0u {
        color = apply_distance_fog(color, world_position, in.position.xy);
    }
#endif

#ifdef TONEMAP_IN_SHADER
    // Off by default: the tone volume holds finished colours, which the camera's
    // tonemapper would grey (see docs/material.md, "Tonemapping").
    if (material.flags & FLAG_TONEMAP) != 0u {
        color = tone_mapping(color, view.color_grading);
    }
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
