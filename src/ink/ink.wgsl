// Ink lines (`InkLineMaterial`): one flat colour, drawn by geometry that the vertex shader
// widens to a width in pixels.
//
// - Silhouette hull (default): the mesh itself, front faces culled, every vertex pushed
//   outwards in screen space along its welded outline normal. Only the pushed-out rim of its
//   back faces shows around the mesh (outer silhouettes) and over whatever lies behind a
//   nearer part (inner silhouettes).
// - Feature edges (`INK_EDGES`): a quad per crease or boundary edge, four vertices at the two
//   endpoints, spread across the edge on screen and pulled towards the camera by a small
//   fraction of its view distance, so that the faces it lies on do not hide it.
//
// Widths are physical pixels (the plugin multiplies the logical width by the scale factor),
// optionally scaled per vertex by curvature: lerp(flat_scale, curved_scale, |2c - 1|), where
// c is the analysed, signed-normalised curvature (0.5 = flat).

#import bevy_pbr::{
    mesh_functions,
    mesh_bindings::mesh,
    mesh_view_bindings::view,
    skinning,
    morph::{morph_position, morph_normal},
    view_transformations::{position_world_to_clip, position_world_to_view, position_view_to_clip},
}

struct InkLine {
    color: vec4<f32>,
    width_px: f32,
    flat_scale: f32,
    curved_scale: f32,
    // Fraction of its depth by which an edge quad is moved towards the camera.
    depth_bias: f32,
}

@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> ink: InkLine;

struct Vertex {
    @builtin(instance_index) instance_index: u32,
    @location(0) position: vec3<f32>,
#ifdef SKINNED
    @location(6) joint_indices: vec4<u32>,
    @location(7) joint_weights: vec4<f32>,
#endif
#ifdef XTOON_CURVATURE
    @location(8) curvature: f32,
#endif
    // Hull: the outline normal (xyz). Edges: the vector to the edge's other end (xyz) and the
    // side of the line this corner lies on (w, ±1).
    @location(10) ink: vec4<f32>,
#ifdef MORPH_TARGETS
    @builtin(vertex_index) index: u32,
#endif
}

#ifdef MORPH_TARGETS
fn morph(vertex_in: Vertex) -> Vertex {
    var vertex = vertex_in;
    let first_vertex = mesh[vertex.instance_index].first_vertex_index;
    let vertex_index = vertex.index - first_vertex;
    let weight_count = bevy_pbr::morph::layer_count(vertex.instance_index);
    for (var i: u32 = 0u; i < weight_count; i++) {
        let weight = bevy_pbr::morph::weight_at(i, vertex.instance_index);
        if weight == 0.0 {
            continue;
        }
        vertex.position += weight * morph_position(vertex_index, i, vertex.instance_index);
#ifndef INK_EDGES
        vertex.ink += vec4<f32>(weight * morph_normal(vertex_index, i, vertex.instance_index), 0.0);
#endif
    }
    return vertex;
}
#endif

// Clip-space position to framebuffer pixels and back (y down, as the viewport is).
fn to_pixels(clip: vec4<f32>) -> vec2<f32> {
    return (clip.xy / clip.w * vec2<f32>(0.5, -0.5) + 0.5) * view.viewport.zw;
}

fn pixel_offset_to_clip(offset: vec2<f32>, w: f32) -> vec2<f32> {
    return offset / view.viewport.zw * vec2<f32>(2.0, -2.0) * w;
}

fn width_px(vertex: Vertex) -> f32 {
#ifdef XTOON_CURVATURE
    let bend = clamp(abs(2.0 * vertex.curvature - 1.0), 0.0, 1.0);
    return ink.width_px * mix(ink.flat_scale, ink.curved_scale, bend);
#else
    return ink.width_px;
#endif
}

@vertex
fn vertex(vertex_in: Vertex) -> @builtin(position) vec4<f32> {
#ifdef MORPH_TARGETS
    let vertex = morph(vertex_in);
#else
    let vertex = vertex_in;
#endif
#ifdef SKINNED
    let world_from_local = skinning::skin_model(
        vertex.joint_indices,
        vertex.joint_weights,
        vertex.instance_index,
    );
#else
    let world_from_local = mesh_functions::get_world_from_local(vertex.instance_index);
#endif
    let world = mesh_functions::mesh_position_local_to_world(
        world_from_local,
        vec4<f32>(vertex.position, 1.0),
    );
    var clip = position_world_to_clip(world.xyz);
    let width = width_px(vertex);

#ifdef INK_EDGES
    let other_world = mesh_functions::mesh_position_local_to_world(
        world_from_local,
        vec4<f32>(vertex.position + vertex.ink.xyz, 1.0),
    );
    let other_clip = position_world_to_clip(other_world.xyz);
    let along = to_pixels(other_clip) - to_pixels(clip);
    let length_px = length(along);
    // Towards the camera by a fraction of the view distance (view space looks down −z), the
    // same for perspective and orthographic views.
    let view_position = position_world_to_view(world.xyz);
    let biased = position_view_to_clip(
        vec3<f32>(view_position.xy, view_position.z + ink.depth_bias * abs(view_position.z)),
    );
    if clip.w > 0.0 && other_clip.w > 0.0 && length_px > 1e-4 {
        let direction = along / length_px;
        let across = vec2<f32>(-direction.y, direction.x) * vertex.ink.w;
        // Half the width to each side, and half a width past the end, so that the edges of
        // a corner join without a notch.
        let offset = (across - direction) * (0.5 * width);
        clip = vec4<f32>(biased.xy + pixel_offset_to_clip(offset, biased.w), biased.zw);
    } else {
        clip = biased;
    }
#else
    // A zero outline normal (an isolated vertex) or one along the view stays in place.
    if dot(vertex.ink.xyz, vertex.ink.xyz) > 1e-12 && clip.w > 0.0 {
#ifdef SKINNED
        let normal_world = skinning::skin_normals(world_from_local, vertex.ink.xyz);
#else
        let normal_world = mesh_functions::mesh_normal_local_to_world(
            vertex.ink.xyz,
            vertex.instance_index,
        );
#endif
        // The screen direction of the normal, from a point a small step along it.
        let tip_clip = position_world_to_clip(world.xyz + normal_world * 1e-3 * clip.w);
        let outward = to_pixels(tip_clip) - to_pixels(clip);
        let outward_px = length(outward);
        if tip_clip.w > 0.0 && outward_px > 1e-6 {
            let offset = outward / outward_px * width;
            clip = vec4<f32>(clip.xy + pixel_offset_to_clip(offset, clip.w), clip.zw);
        }
    }
#endif
    return clip;
}

@fragment
fn fragment() -> @location(0) vec4<f32> {
    return ink.color;
}
