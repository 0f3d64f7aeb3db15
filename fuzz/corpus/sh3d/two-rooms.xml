<?xml version='1.0'?>
<home version='5500' name='TwoRooms.sh3d' wallHeight='250.0'>
  <level id='level0' name='Ground' elevation='0.0' floorThickness='12.0' height='250.0' elevationIndex='0'/>
  <pieceOfFurniture level='level0' catalogId='eTeks#armchair' name='Armchair' model='armchair.obj' x='120.5' y='80.0' angle='1.5707964' width='87.0' depth='92.0' height='87.0' modelMirrored='true'>
    <material name='iris' color='FF00376B'/>
  </pieceOfFurniture>
  <furnitureGroup level='level0' name='Bed' x='300' y='200' width='150' depth='200' height='80'>
    <pieceOfFurniture catalogId='eTeks#bed' name='Bed' model='bed.obj' x='300' y='200' angle='4.712389' width='144.6' depth='193.1' height='52.8' modelRotation='0 0 -1 0 1 0 1 0 0'/>
    <light catalogId='eTeks#lamp' name='Lamp' model='lamp.obj' x='380' y='110' elevation='50' width='30' depth='30' height='60' power='0.5'/>
  </furnitureGroup>
  <doorOrWindow level='level0' catalogId='eTeks#door' name='Door' model='door.obj' x='250' y='150' angle='1.5707964' width='92.5' depth='14.5' height='208.5' wallThickness='0.5' wallDistance='0.07'>
    <sash xAxis='0.05' yAxis='0.58' width='0.89' startAngle='0.0' endAngle='-1.5707964'/>
  </doorOrWindow>
  <wall id='wall0' level='level0' wallAtStart='wall3' wallAtEnd='wall1' xStart='0' yStart='0' xEnd='500' yEnd='0' height='250.0' thickness='20.0'/>
  <wall id='wall1' level='level0' wallAtStart='wall0' wallAtEnd='wall2' xStart='500' yStart='0' xEnd='500' yEnd='300' height='250.0' heightAtEnd='200.0' thickness='20.0'/>
  <wall id='wall2' level='level0' wallAtStart='wall1' wallAtEnd='wall3' xStart='500' yStart='300' xEnd='0' yEnd='300' thickness='20.0' arcExtent='0.6981317'/>
  <wall id='wall3' level='level0' wallAtStart='wall2' wallAtEnd='wall0' xStart='0' yStart='300' xEnd='0' yEnd='0' thickness='20.0'/>
  <wall id='wall4' level='level0' wallAtStart='wall0' wallAtEnd='wall2' xStart='250' yStart='0' xEnd='250' yEnd='300' thickness='10.0'/>
  <room level='level0' name='Living room' areaVisible='true'>
    <point x='0' y='0'/>
    <point x='250' y='0'/>
    <point x='250' y='300'/>
    <point x='0' y='300'/>
  </room>
  <room level='level0' name='Bedroom' ceilingVisible='false'>
    <point x='250' y='0'/>
    <point x='500' y='0'/>
    <point x='500' y='300'/>
    <point x='250' y='300'/>
  </room>
</home>
