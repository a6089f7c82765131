<?xml version="1.0" encoding="utf-8"?>
<!-- A small scene for comparing bdpm with Mitsuba 3 (tools/compare_mitsuba.py): a closed
     box of rectangles (one-sided diffuse walls facing inwards, the front wall behind the
     camera), a rotated diffuse cube, a mirror sphere, a diffuse sphere, a disk on the back
     wall and a rectangular area light facing down. Every element maps exactly onto bdpm's
     models (docs/mitsuba.md), up to the tessellation of the spheres and the disk. Glass is
     compared in docs/examples/caustics.xml (docs/mitsuba.md). -->
<scene version="3.0.0">
    <default name="res" value="128"/>
    <default name="spp" value="64"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1, 3.2" target="0, 1, 0" up="0, 1, 0"/>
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

    <!-- The box spans [-1, 1] x [0, 2] x [-1, 4]; every wall faces the inside. -->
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

    <shape type="cube">
        <transform name="to_world">
            <scale value="0.3"/>
            <rotate y="1" angle="25"/>
            <translate x="-0.45" y="0.3" z="-0.3"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.45" y="0.35" z="-0.2"/>
        <float name="radius" value="0.35"/>
        <bsdf type="conductor"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.05" y="0.25" z="0.45"/>
        <float name="radius" value="0.25"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.3, 0.7"/></bsdf>
    </shape>
    <shape type="disk"> <!-- a yellow disk on the back wall, just in front of it -->
        <transform name="to_world">
            <scale value="0.3"/>
            <translate x="0.3" y="1.3" z="-0.99"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.7, 0.1"/></bsdf>
    </shape>

    <shape type="rectangle"> <!-- the light: 0.5 x 0.5 just below the ceiling, facing down -->
        <transform name="to_world">
            <scale value="0.25"/>
            <rotate x="1" angle="90"/>
            <translate y="1.99" z="0.2"/>
        </transform>
        <ref id="black"/>
        <emitter type="area">
            <rgb name="radiance" value="18, 15, 10"/>
        </emitter>
    </shape>
</scene>
