<?xml version="1.0" encoding="utf-8"?>
<!-- Caustics in a Mitsuba 3 scene: a box room lit by a small area light near the back of
     the ceiling, a glass ball (dielectric, a PLY mesh with normals) on the floor, a mirror
     (conductor, a PLY quad of two triangles) leaning against the right wall, and a diffuse
     hexagonal pedestal (a PLY mesh without normals) carrying a smaller glass ball. The ball
     focuses the light into a bright caustic on the floor in front of it (inside its shadow,
     towards the camera), and the mirror throws a reflected image of the light onto the
     lower left wall: light - specular - diffuse - camera paths, which photon mapping renders
     directly and a path tracer only finds when a BSDF sample happens to hit the light.

     The meshes come from tools/make_caustics_meshes.py (one PLY encoding each: the ball
     binary little endian, the mirror ASCII, the pedestal binary big endian). How to
     render it, the picture and the comparison with Mitsuba: docs/mitsuba.md. -->
<scene version="3.0.0">
    <default name="res" value="256"/>
    <default name="spp" value="32"/>

    <integrator type="path"/>

    <sensor type="perspective">
        <float name="fov" value="48"/>
        <transform name="to_world">
            <lookat origin="0, 1, 3.6" target="0, 0.75, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.75, 0.74, 0.7"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.65, 0.08, 0.06"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.12, 0.5, 0.1"/></bsdf>
    <bsdf type="diffuse" id="black"><rgb name="reflectance" value="0"/></bsdf>
    <bsdf type="dielectric" id="glass">
        <string name="int_ior" value="bk7"/>
        <string name="ext_ior" value="air"/>
    </bsdf>
    <!-- twosided: the back of the mirror reflects too, as the core's mirror does -->
    <bsdf type="twosided" id="mirror"><bsdf type="conductor"/></bsdf>

    <!-- The room spans [-1, 1] x [0, 2] x [-1, 4]; every wall faces the inside. -->
    <shape type="rectangle"> <!-- floor, normal +y -->
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale x="1" y="1" z="2.5"/>
            <translate z="1.5"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle"> <!-- ceiling, normal -y -->
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <scale x="1" y="1" z="2.5"/>
            <translate y="2" z="1.5"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle"> <!-- back wall, normal +z -->
        <transform name="to_world">
            <translate y="1" z="-1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle"> <!-- front wall behind the camera, normal -z -->
        <transform name="to_world">
            <rotate y="1" angle="180"/>
            <translate y="1" z="4"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle"> <!-- left wall (x = -1), normal +x -->
        <transform name="to_world">
            <rotate y="1" angle="90"/>
            <scale x="1" y="1" z="2.5"/>
            <translate x="-1" y="1" z="1.5"/>
        </transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle"> <!-- right wall (x = 1), normal -x -->
        <transform name="to_world">
            <rotate y="1" angle="-90"/>
            <scale x="1" y="1" z="2.5"/>
            <translate x="1" y="1" z="1.5"/>
        </transform>
        <ref id="green"/>
    </shape>

    <!-- Glass ball of radius 0.3 resting on the floor, in front of the light. -->
    <shape type="ply">
        <string name="filename" value="caustics/glass-ball.ply"/>
        <transform name="to_world">
            <scale value="0.3"/>
            <translate x="-0.2" y="0.3" z="0.9"/>
        </transform>
        <ref id="glass"/>
    </shape>

    <!-- A 0.9 x 0.6 mirror leaning against the right wall, facing left and 35 degrees up. -->
    <shape type="ply">
        <string name="filename" value="caustics/mirror.ply"/>
        <transform name="to_world">
            <scale x="0.45" y="0.3" z="1"/>
            <rotate y="1" angle="-90"/>
            <rotate z="1" angle="-35"/>
            <translate x="0.8" y="0.25" z="-0.2"/>
        </transform>
        <ref id="mirror"/>
    </shape>

    <!-- A diffuse hexagonal pedestal in the back left corner, with a glass ball on top. -->
    <shape type="ply">
        <string name="filename" value="caustics/pedestal.ply"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world">
            <scale x="0.18" y="0.5" z="0.18"/>
            <translate x="-0.6" z="-0.6"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="ply">
        <string name="filename" value="caustics/glass-ball.ply"/>
        <transform name="to_world">
            <scale value="0.15"/>
            <translate x="-0.6" y="0.65" z="-0.6"/>
        </transform>
        <ref id="glass"/>
    </shape>

    <!-- The light: 0.24 x 0.24 just below the ceiling near the back wall, facing down. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.12"/>
            <rotate x="1" angle="90"/>
            <translate x="0" y="1.99" z="-0.8"/>
        </transform>
        <ref id="black"/>
        <emitter type="area">
            <rgb name="radiance" value="62, 53, 37"/>
        </emitter>
    </shape>
</scene>
