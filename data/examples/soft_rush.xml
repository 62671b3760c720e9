<?xml version="1.0" ?>
<!-- A clump of soft rush: 19 stems from one root, each ending in a knot that carries a
     loose head of spikelets, a seed at each spikelet's tip. Arbaro's extensions at work:
     0Branches (stems), 0BranchDist (their spread), 1BranchDist 0 (the head grows from one
     point), a negative Leaves (a fan of one at every tip, clones included), Smooth. -->
<arbaro>
  <species name="soft_rush">
    <param name="Shape" value="3"/>
    <param name="Levels" value="3"/>
    <param name="Scale" value="0.6"/>
    <param name="ScaleV" value="0.15"/>
    <param name="BaseSize" value="0.85"/>
    <param name="Ratio" value="0.006"/>
    <param name="RatioPower" value="0.6"/>
    <param name="Flare" value="0"/>
    <param name="Smooth" value="0.5"/>
    <param name="Leaves" value="-1"/>
    <param name="LeafShape" value="disc"/>
    <param name="LeafScale" value="0.006"/>
    <param name="LeafScaleX" value="0.6"/>
    <param name="LeafStemLen" value="0"/>
    <param name="LeafBend" value="0"/>
    <param name="LeafDistrib" value="3"/>
    <param name="0Branches" value="19"/>
    <param name="0BranchDist" value="0.04"/>
    <param name="0DownAngle" value="6"/>
    <param name="0DownAngleV" value="22"/>
    <param name="0Rotate" value="137.5"/>
    <param name="0RotateV" value="30"/>
    <param name="0Length" value="1"/>
    <param name="0LengthV" value="0.1"/>
    <param name="0Taper" value="1"/>
    <param name="0CurveRes" value="8"/>
    <param name="0Curve" value="-6"/>
    <param name="0CurveBack" value="15"/>
    <param name="0CurveV" value="30"/>
    <param name="1Branches" value="1"/>
    <param name="1BranchDist" value="0"/>
    <param name="1Length" value="0.004"/>
    <param name="1Taper" value="0"/>
    <param name="1CurveRes" value="1"/>
    <param name="1DownAngle" value="18"/>
    <param name="2Branches" value="40"/>
    <param name="2Length" value="18"/>
    <param name="2LengthV" value="8"/>
    <param name="2Taper" value="0.4"/>
    <param name="2SegSplits" value="0.3"/>
    <param name="2SplitAngle" value="7"/>
    <param name="2SplitAngleV" value="3"/>
    <param name="2CurveRes" value="4"/>
    <param name="2Curve" value="25"/>
    <param name="2CurveV" value="12"/>
    <param name="2DownAngle" value="38"/>
    <param name="2DownAngleV" value="30"/>
    <param name="2Rotate" value="137"/>
    <param name="2RotateV" value="35"/>
    <param name="3DownAngle" value="0"/>
    <param name="3Rotate" value="0"/>
  </species>
</arbaro>
