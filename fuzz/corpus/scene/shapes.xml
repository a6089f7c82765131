<scene version="3.0.0">
    <default name="w" value="8"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <string name="fov_axis" value="smaller"/>
        <transform name="to_world"><lookat origin="0, 1, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="6"/><rfilter type="box"/></film>
    </sensor>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <bsdf type="twosided" id="white"><bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf></bsdf>
    <bsdf type="roughplastic" id="plastic"><float name="alpha" value="0.2"/></bsdf>
    <shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform><ref id="white"/></shape>
    <shape type="cube"><transform name="to_world"><scale value="0.5"/><translate x="-1" y="0.5"/></transform><ref id="plastic"/></shape>
    <shape type="sphere"><point name="center" x="1" y="0.5" z="0"/><float name="radius" value="0.5"/><bsdf type="dielectric"/></shape>
    <shape type="disk"><transform name="to_world"><matrix value="0.5 0 0 0  0 0.5 0 2  0 0 0.5 0  0 0 0 1"/><rotate x="1" angle="90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="5"/></emitter></shape>
    <shape type="rectangle"><bsdf type="roughconductor"><rgb name="eta" value="0.2 0.9 1.1"/><rgb name="k" value="3.9 2.4 2.2"/></bsdf>
        <transform name="to_world"><translate z="-2" y="1"/></transform></shape>
    <shape type="rectangle"><bsdf type="conductor"/><boolean name="flip_normals" value="true"/></shape>
    <emitter type="point"><point name="position" x="0" y="3" z="1"/><rgb name="intensity" value="2"/></emitter>
    <emitter type="directional"><vector name="direction" x="0" y="-1" z="-1"/><rgb name="irradiance" value="0.5"/></emitter>
    <emitter type="constant"><rgb name="radiance" value="0.1"/></emitter>
</scene>
