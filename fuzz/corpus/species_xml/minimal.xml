<?xml version='1.0' ?>
<arbaro>
  <species name='minimal'>
    <param name='Shape' value='7'/>
    <param name='Levels' value='2'/>
    <param name='Scale' value='5.0'/>
    <param name="Ratio" value="0.02"/>
    <param name='0Length' value='1.0'/>
    <param name='0CurveRes' value='4'/>
    <param name='1Branches' value='10'/>
    <param name='1Length' value='0.4'/>
    <param name='1DownAngle' value='-45'/>
    <param name='1Rotate' value='140'/>
    <param name='Smooth' value='0.5'/>
  </species>
</arbaro>
