<home><wall id='w' wallAtStart='a' wallAtEnd='b' xStart='1' yStart='1' xEnd='1' yEnd='1' thickness='5'/></home>
